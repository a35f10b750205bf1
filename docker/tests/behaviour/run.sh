#!/usr/bin/env bash
# The behavioural checks against the image: the C++ tests that run otoc-server as a
# process, with ServerProcess's container backend (OTOC_TEST_IMAGE: each server that image's
# otoc-server in a container of its own). Durability: kill -9 mid-solve and mid-sweep,
# restart, every accepted job succeeds; SIGTERM through docker stop exits 0 within the
# grace period and keeps jobs queued. Cluster: three nodes on one PostgreSQL (a cluster of
# this script's own, as the CTest fixture starts), one killed with kill -9 mid-run, every
# job succeeds exactly once.
#   docker/tests/behaviour/run.sh IMAGE BUILD_DIR   (BUILD_DIR: where `make test` built)
. "$(dirname "$0")/../lib.sh"
image=${1:?usage: docker/tests/behaviour/run.sh IMAGE BUILD_DIR}
build=${2:?usage: docker/tests/behaviour/run.sh IMAGE BUILD_DIR}
pg=$(mktemp -d /tmp/otoc-test-pg-behaviour.XXXXXX)
cleanup() { tests/support/pg_cluster.sh stop "$pg" >/dev/null 2>&1; rm -rf "$pg"; }
tests/support/pg_cluster.sh start "$pg" >/dev/null

run() {  # run BINARY CASES MIN: the test cases matching CASES, each server in a container
  local since out n started
  since=$(date +%s)
  out=$(OTOC_TEST_IMAGE=$image OTOC_TEST_PG_DIR=$pg "$build/bin/$1" --test-case="$2" 2>&1) \
    || { echo "$out" | tail -40; check "$1 --test-case='$2' against $image" false; }
  n=$(sed -n 's/^\[doctest\] test cases: *\([0-9]*\) | *\([0-9]*\) passed.*/\2/p' <<<"$out")
  started=$(docker events --since "$since" --until "$(date +%s)" --filter type=container \
    --filter event=start --format '{{.Actor.Attributes.name}}' | grep -c '^otoc-test-' || true)
  check "$2: ${n:-0} test cases passed, $started servers in containers of $image" \
    test "${n:-0}" -ge "$3" -a "$started" -ge "$3"
}
run otoc_server_tests 'durability: *' 3
run otoc_server_store_tests 'cluster: three nodes*' 1
