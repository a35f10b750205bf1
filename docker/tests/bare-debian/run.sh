#!/usr/bin/env bash
# The README's "Two commands", exactly as printed, on a clean clone of HEAD in a container
# of the bare base image (debootstrap minbase: no make, compiler, curl, CA certificates,
# git or Node.js), as root: the run command until the server answers /api/v1/health and
# serves the dashboard, then Ctrl-C, which must stop it; with OTOC_BARE_TEST=1 the test
# command after it, to its end. The container gets what an image build gets: this
# machine's Debian sources and the apt settings that reach them, its extra CA certificates,
# proxy variables and downloaded packages (from docker/provision.sh), the host network.
#   docker/tests/bare-debian/run.sh [BASE_IMAGE]      (OTOC_BARE_TIMEOUT: seconds per command, 2700)
# A compiler cache in the environment (CMAKE_CXX_COMPILER_LAUNCHER=ccache with
# CCACHE_REMOTE_STORAGE=file://DIR, as .ci/run sets) is passed on, with ccache installed
# after the bareness check and the clone mounted where this checkout is: the same paths,
# so that the compile of the host's build is reused. CMAKE_FLAGS is passed on too. With
# OTOC_CCACHE_AFTER=FILE the compiles wait until FILE exists and fail unless it says
# "passed" (.ci/run: the host build's end), so the packages install while it fills the cache.
. "$(dirname "$0")/../lib.sh"
base=${1:-${BASE_IMAGE:-debian:bookworm-slim}}
dir=${OTOC_DOCKER_DIR:?source the env file of docker/provision.sh}
# A bound against a hang, not a target: on two cores shared at a load average of 20, the
# packages alone took 11 minutes and the compile as long again.
timeout=${OTOC_BARE_TIMEOUT:-2700}
name=otoc-bare-$$
work=$(mktemp -d "$dir/bare.XXXXXX")
cleanup() { docker rm -f "$name" >/dev/null 2>&1; rm -rf "$work"; }
stamp() { while IFS= read -r line; do printf '%4d %s\n' "$((SECONDS - t0))" "$line"; done; }

git clone -q --no-local --no-checkout . "$work/clone" && git -C "$work/clone" checkout -q --detach HEAD
[[ -z $(git status --porcelain --untracked-files=no) ]] || echo "note: uncommitted changes are not in the clean clone of HEAD"
mapfile -t cmds < <(awk '/^## / {s = ($0 == "## Two commands")} s && /^```/ {if (b) exit; b = 1; next} s && b' "$work/clone/README.md" \
  | sed 's/[[:space:]]#.*$//; s/[[:space:]]*$//' | grep -v '^$')
check "README.md's Two commands block has two commands (${cmds[*]})" test "${#cmds[@]}" = 2
run_cmd=${cmds[0]} test_cmd=${cmds[1]}
in_ci() { grep -qF -- "run_test() { $test_cmd; }" "$work/clone/.ci/run"; }  # its test stage
check ".ci/run runs the README's test command as printed ($test_cmd)" in_ci

port=$(free_port)
src=$PWD
opts=(--network host --shm-size 1g -e CI=true -e "OTOC_PORT=$port" -w "$src" -v "$work/clone:$src"
      -v "$dir/sources.list:/etc/apt/sources.list:ro")
for f in "$dir"/apt.conf.d/*; do [[ -f $f ]] && opts+=(-v "$f:/etc/apt/apt.conf.d/${f##*/}:ro"); done
[[ -d /usr/local/share/ca-certificates ]] && opts+=(-v /usr/local/share/ca-certificates:/usr/local/share/ca-certificates:ro)
for v in http_proxy https_proxy no_proxy HTTP_PROXY HTTPS_PROXY NO_PROXY NODE_EXTRA_CA_CERTS CMAKE_FLAGS; do
  [[ -n ${!v:-} ]] && opts+=(-e "$v=${!v}")
done
if [[ -d $dir/apt-cache ]]; then
  echo 'Dir::Cache::Archives "/var/cache/apt-host/";' >"$work/apt-cache.conf"
  opts+=(-v "$dir/apt-cache:/var/cache/apt-host" -v "$work/apt-cache.conf:/etc/apt/apt.conf.d/90host-cache:ro")
fi
ccache_dir=
if [[ ${CMAKE_CXX_COMPILER_LAUNCHER:-} == ccache && ${CCACHE_REMOTE_STORAGE:-} == file://* ]]; then
  ccache_dir=${CCACHE_REMOTE_STORAGE#file://}
  ccache_dir=${ccache_dir%%|*}
  launcher=ccache
  if [[ -n ${OTOC_CCACHE_AFTER:-} ]]; then  # the cache's filler still compiles: wait for it
    printf '#!/bin/sh\nuntil [ -e "%s" ]; do sleep 1; done\n[ "$(cat "%s")" = passed ] || exit 1\nexec ccache "$@"\n' \
      "$OTOC_CCACHE_AFTER" "$OTOC_CCACHE_AFTER" >"$work/ccache-after"
    chmod +x "$work/ccache-after"
    launcher=/usr/local/bin/ccache-after
    opts+=(-v "$work/ccache-after:$launcher:ro" -v "${OTOC_CCACHE_AFTER%/*}:${OTOC_CCACHE_AFTER%/*}:ro")
  fi
  opts+=(-v "$ccache_dir:$ccache_dir" -e "CMAKE_CXX_COMPILER_LAUNCHER=$launcher"
         -e "CCACHE_REMOTE_STORAGE=$CCACHE_REMOTE_STORAGE" -e CCACHE_REMOTE_ONLY=true
         -e "CCACHE_DEPEND=${CCACHE_DEPEND:-false}")
fi
docker run -d --name "$name" "${opts[@]}" "$base" sleep infinity >/dev/null
check "a container of $base has no make, cc or node" \
  docker exec "$name" sh -c 'for c in make cc node; do ! command -v $c >/dev/null || exit 1; done'
if [[ -n $ccache_dir ]]; then
  docker exec "$name" sh -c 'apt-get update -qq && apt-get install -y -qq --no-install-recommends ccache' >"$work/ccache.log" 2>&1 \
    || { tail "$work/ccache.log"; exit 1; }
fi

# The run command in a session of its own, so that Ctrl-C (SIGINT to its process group)
# reaches make and the server as from a terminal.
t0=$SECONDS epoch0=$(date +%s)
docker exec "$name" setsid -w bash -c 'echo $$ >/tmp/run.pid; exec bash -c "$1"' _ "$run_cmd" \
  > >(stamp >"$work/run.log") 2>&1 &
run_pid=$!
health() { http GET "http://127.0.0.1:$port/api/v1/health"; }
while [[ $(health) != 200 ]] && kill -0 "$run_pid" 2>/dev/null && ((SECONDS - t0 < timeout)); do sleep 2; done
took=$((SECONDS - t0))
[[ $(health) == 200 ]] || tail -30 "$work/run.log"
cmake_at=$(awk '$2 == "cmake" && $3 == "-S" {print $1; exit}' "$work/run.log")
hits=$({ docker exec "$name" sh -c 'command -v ccache >/dev/null && ccache --print-stats' 2>/dev/null || true; } \
  | awk -F'\t' '$1 ~ /^(direct|preprocessed)_cache_hit$/ {h += $2} $1 == "cache_miss" {m = $2}
                END {if (NR) printf ", compiler cache: %d hits, %d misses", h, m}')
# The container's CPU so far (its cgroup, v1 or v2): what the host's CPU figures leave out.
cpu=$(docker exec "$name" sh -c 'cat /sys/fs/cgroup/cpuacct/cpuacct.usage 2>/dev/null ||
  awk "\$1 == \"usage_usec\" {print \$2 * 1000}" /sys/fs/cgroup/cpu.stat' 2>/dev/null | awk '{printf "%.0f", $1 / 1e9}')
filled=
[[ -e ${OTOC_CCACHE_AFTER:-/nonexistent} ]] && filled=", cache filled at $(($(stat -c %Y "$OTOC_CCACHE_AFTER") - epoch0)) s"
check "'$run_cmd' serves /api/v1/health after $took s (cmake from ${cmake_at:-?} s$filled$hits, CPU ${cpu:-?} s)" test "$(health)" = 200
# The host's compile hits here only where every header is the same: a development package
# of another version (this machine behind its mirror) makes all that include it misses.
if [[ -n $ccache_dir ]]; then
  skew=$(LC_ALL=C join <(dpkg-query -W -f '${Package} ${Version}\n' | LC_ALL=C sort) \
    <(docker exec "$name" dpkg-query -W -f '${Package} ${Version}\n' | LC_ALL=C sort) \
    | awk '$1 ~ /-dev$/ && $2 != $3 {printf " %s %s (container %s)", $1, $2, $3}')
  [[ -z $skew ]] || echo "note: headers of other versions here than in the container:$skew"
fi
check "'$run_cmd' serves the dashboard at /" test "$(http GET "http://127.0.0.1:$port/")" = 200
docker exec "$name" bash -c 'kill -INT -- "-$(</tmp/run.pid)"'
stopped() { ! kill -0 "$run_pid" 2>/dev/null && [[ $(health) == 000 ]]; }
check "Ctrl-C stops '$run_cmd' and its server within 30 s" until_true 30 stopped

if [[ ${OTOC_BARE_TEST:-0} == 1 ]]; then
  t0=$SECONDS
  rc=0
  timeout "$timeout" docker exec "$name" bash -c "$test_cmd" > >(stamp >"$work/test.log") 2>&1 || rc=$?
  summary=$(grep -oE '[0-9]+% tests passed, [0-9]+ tests failed out of [0-9]+' "$work/test.log" | tail -1)
  ((rc == 0)) || { grep -E 'Failed|\*\*\*|Not Run' "$work/test.log" | tail -20; tail -30 "$work/test.log"; }
  check "'$test_cmd' passes in $((SECONDS - t0)) s (${summary:-no CTest summary})" \
    test "$rc" = 0 -a "${summary%% *}" = 100%
fi
