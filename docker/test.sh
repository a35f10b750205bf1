#!/usr/bin/env bash
# The container test, by hand, on a Debian 12 machine as root with no Docker and no image
# registry (.ci/run runs the same pieces as stages of CI):
#   1. docker/provision.sh: docker.io, a private dockerd, the base image by debootstrap,
#      the postgres:15 stand-in, Compose; all of it undone at the end, also on failure;
#   2. the image, as the README builds it: docker build -f docker/Dockerfile, with the
#      test suites in its build stage (OTOC_DOCKER_RUN_TESTS=0 passes RUN_TESTS=0);
#   3. the checks in docker/tests/, each NAME/run.sh on its own: image (the image as
#      shipped), compose (the Compose files), behaviour (the C++ durability and cluster
#      tests against the image; their test binaries built in BUILD first), bare-debian
#      (the README's two commands in a bare Debian 12 container).
#   docker/test.sh [CHECK...]        (default: all four, in that order)
# Environment: OTOC_IMAGE (otoc:test), BUILD (build), OTOC_DOCKER_RUN_TESTS,
# OTOC_BARE_TEST (1: the README's test command too in the bare container), and
# docker/provision.sh's (BASE_IMAGE, OTOC_DOCKER_DATA_ROOT, OTOC_DOCKER_APT_CACHE).
set -euo pipefail
cd "$(dirname "$0")/.."
image=${OTOC_IMAGE:-otoc:test}
build=${BUILD:-build}
checks=("$@")
((${#checks[@]})) || checks=(image compose behaviour bare-debian)
for c in "${checks[@]}"; do [[ -x docker/tests/$c/run.sh ]] || { echo "no check docker/tests/$c" >&2; exit 2; }; done
t0=$SECONDS
dir=$(mktemp -u /tmp/otoc-docker.XXXXXX)
trap 'docker/provision.sh down "$dir"; echo "docker/test.sh: $((SECONDS - t0)) s"' EXIT
trap 'exit 130' INT TERM
docker/provision.sh up "$dir"
. "$dir/env"

if [[ " ${checks[*]} " =~ \ (image|compose|behaviour)\  ]]; then
  [[ -f static/node_modules/uplot/dist/uPlot.iife.min.js ]] || scripts/setup.sh
  t=$SECONDS
  echo "docker build -f docker/Dockerfile -t $image . (log $dir/build.log)"
  docker build ${OTOC_DOCKER_RUN_TESTS:+--build-arg RUN_TESTS="$OTOC_DOCKER_RUN_TESTS"} \
    --build-arg OTOC_COMMIT="$(git rev-parse HEAD 2>/dev/null || echo unknown)" \
    -f docker/Dockerfile -t "$image" . >"$dir/build.log" 2>&1 || { tail -60 "$dir/build.log"; exit 1; }
  grep -E 'tests passed|tests failed|Total Test time|runtime packages:' "$dir/build.log" || true
  echo "ok: image $image built ($((SECONDS - t)) s)"
fi
if [[ " ${checks[*]} " == *" behaviour "* ]]; then
  scripts/setup.sh --test  # what `make test` builds with, PostgreSQL among it
  [[ -f $build/CMakeCache.txt ]] || cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$build" -j "$(nproc)" --target otoc_server_tests otoc_server_store_tests >/dev/null
fi
export OTOC_BARE_TEST=${OTOC_BARE_TEST:-1}
for c in "${checks[@]}"; do
  t=$SECONDS
  case $c in
    behaviour) docker/tests/behaviour/run.sh "$image" "$build" ;;
    bare-debian) docker/tests/bare-debian/run.sh "$BASE_IMAGE" ;;
    *) "docker/tests/$c/run.sh" "$image" ;;
  esac
  echo "docker/tests/$c: passed ($((SECONDS - t)) s)"
done
