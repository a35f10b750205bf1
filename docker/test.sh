#!/usr/bin/env bash
# Container test (issue 5): builds the image, runs it with a named volume, submits the
# fig4a preset through the published loopback port, checks J, restarts the container and
# checks the job is still there, then removes everything it made.
# Before that (issue 8) it runs the README's two commands, as printed in its "Two commands"
# block, on a clean clone of HEAD in a container made from the bare base image: the run
# command until the server answers /api/v1/health, then Ctrl-C; the test command to the end.
# Then (issue 11) it brings up docker/compose.cluster.yaml with the image: PostgreSQL, one
# API node and two worker nodes; submits 50 jobs, docker-kills a worker while it runs
# some, and checks that every job succeeds; then removes the cluster with its volume.
#
# Works on a fresh Debian 12 machine as root with no Docker and no image registry:
#   - installs Debian's docker.io (and debootstrap, curl) when missing;
#   - uses a Docker daemon that already answers, or else starts its own dockerd
#     (private socket, data root and pid file) and stops it by PID at the end;
#   - when the base image is absent, builds one with debootstrap --variant=minbase from the
#     Debian mirror that apt on this machine is configured with, and docker-imports it;
#   - when postgres:15 is absent, builds a stand-in with that tag from Debian's
#     postgresql-15 (docker/postgres-standin);
#   - installs Debian's docker-compose (1.29; Debian 12 has no Compose v2 plugin) when
#     neither `docker compose` nor `docker-compose` is there.
# Downloads overlap compiles: the image build, the postgres:15 stand-in and the Compose
# install run in the background during the bare container's run command; debootstrap and
# apt in the bare container take packages this machine's apt has already downloaded
# (checksums verified) from a hard-linked copy of /var/cache/apt/archives.
#
# Environment:
#   BASE_IMAGE             base of both stages (default debian:bookworm-slim)
#   OTOC_IMAGE             tag to build (default otoc:test)
#   OTOC_DOCKER_DATA_ROOT  data root for the private dockerd; when set it is kept, with
#                          the images in it, so a second run reuses the base and the cache
#   OTOC_DOCKER_RUN_TESTS  1 (default) runs the unit tests in the image's build stage
#   OTOC_DOCKER_TIMEOUT    seconds allowed for the image build (default 1500)
#   OTOC_DOCKER_BARE       1 (default) runs the README's commands in the bare container
#   OTOC_DOCKER_BARE_TIMEOUT  seconds allowed for each of them there (default 1200)
#   OTOC_DOCKER_BARE_TEST  1 (default) runs the test command there too, after the run
#                          command; 0 runs only the run command (.ci/run: its host stage
#                          has just run the test command on a fresh machine)
#   OTOC_DOCKER_APT_CACHE  1 (default) shares this machine's downloaded packages; 0 does not
set -uo pipefail
cd "$(dirname "$0")/.."

BASE_IMAGE=${BASE_IMAGE:-debian:bookworm-slim}
IMAGE=${OTOC_IMAGE:-otoc:test}
RUN_TESTS=${OTOC_DOCKER_RUN_TESTS:-1}
BUILD_TIMEOUT=${OTOC_DOCKER_TIMEOUT:-1500}
BARE=${OTOC_DOCKER_BARE:-1}
BARE_TIMEOUT=${OTOC_DOCKER_BARE_TIMEOUT:-1200}
BARE_TEST=${OTOC_DOCKER_BARE_TEST:-1}
EXPECTED_J=8.629
NAME=otoc-test-$$
VOLUME=otoc-test-data-$$

T0=$SECONDS
exec {OUT}>&1 {ERR}>&2
PASSED=0
FAILED=0
WORK=$(mktemp -d /tmp/otoc-docker.XXXXXX)
DOCKERD_PID=
OWN_DATA_ROOT=
MADE_DOCKER0=
IMPORTED_BASE=
BARE_CONTAINER=
BARE_RM_PID=
BUILT_IMAGE=
BUILT_PG=
CLUSTER_UP=
COMPOSE=()
CONTAINERS=()

log()  { printf '[docker/test %4ds] %s\n' "$((SECONDS - T0))" "$*"; }
pass() { PASSED=$((PASSED + 1)); printf 'PASS: %s\n' "$*"; }
fail() { FAILED=$((FAILED + 1)); printf 'FAIL: %s\n' "$*"; }
die()  { fail "$*"; exit 1; }
abort() { log "stopping: $*"; exit 1; }   # after a check that already counted the failure
# Long steps run in the background so that a signal reaches the trap at once; the trap
# passes it on (timeout hands it to its command).
BG=
bg_wait() {  # bg_wait LOG command...: runs it with its output in LOG and waits for it
  local out=$1; shift
  "$@" >"$out" 2>&1 &
  BG=$!; wait "$BG"; local rc=$?; BG=; return "$rc"
}
check() {  # check "what" command...
  local what=$1; shift
  if "$@"; then pass "$what"; else fail "$what"; return 1; fi
}

# ------------------------------------------------------------------------- clean-up
unmount_under() {  # unmount_under DIR: unmounts what is mounted below DIR; fails if any stays
  local m
  for m in $(awk -v d="$1/" 'index($2, d) == 1 {print $2}' /proc/mounts | sort -r); do
    umount "$m" 2>/dev/null || umount -l "$m" 2>/dev/null
  done
  if awk -v d="$1/" 'index($2, d) == 1 {found=1} END {exit !found}' /proc/mounts; then
    log "left $1 in place: something is still mounted under it"
    return 1
  fi
}
# A run killed without its trap (SIGKILL: a session's end, a CI timeout) leaves its work
# folder with mounts in it: its data root, its overlay layers, and its containers' network
# namespaces, whose veths stay on docker0 with their addresses. The next run's first
# container gets the same address (172.17.0.2), and its published port answers with
# resets, which is how it was found. Each folder whose dockerd is gone goes, mounts first.
reclaim_killed_runs() {
  local dir pid
  for dir in /tmp/otoc-docker.*; do
    [[ -d $dir && $dir != "$WORK" ]] || continue
    pid=$(cat "$dir/dockerd.pid" 2>/dev/null)
    if [[ -n $pid && $(cat "/proc/$pid/comm" 2>/dev/null) == dockerd ]]; then
      log "$dir: its dockerd ($pid) still runs; left alone"
      continue
    fi
    log "reclaiming what a killed run left: $dir"
    unmount_under "$dir" && rm -rf "$dir"
  done
}
cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  set +e
  exec 1>&"$OUT" 2>&"$ERR"   # wherever the script stopped, report on its own output
  if [[ -n "$BG" ]]; then kill -TERM "$BG" 2>/dev/null; wait "$BG" 2>/dev/null; fi
  for p in ${PG_BUILD_PID:-} ${COMPOSE_PID:-} ${IMAGE_BUILD_PID:-}; do
    kill -TERM $(ps -o pid= --ppid "$p" 2>/dev/null) "$p" 2>/dev/null; wait "$p" 2>/dev/null
  done
  if [[ -n "${DOCKER:-}" ]] && "${DOCKER[@]}" info >/dev/null 2>&1; then
    if ((FAILED)) && ((${#CONTAINERS[@]})); then
      for c in "${CONTAINERS[@]}"; do
        log "last log lines of container $c:"
        "${DOCKER[@]}" logs --tail 30 "$c" 2>&1 | sed 's/^/    /'
      done
    fi
    for c in "${CONTAINERS[@]}"; do "${DOCKER[@]}" rm -f "$c" >/dev/null 2>&1; done
    if [[ -n "$CLUSTER_UP" ]]; then
      if ((FAILED)); then
        log "last log lines of the cluster's services:"
        cluster_compose logs --no-color --tail 25 2>&1 | sed 's/^/    /'
      fi
      timeout 120 "${CLUSTER_CMD[@]}" down -v --timeout 5 >/dev/null 2>&1 \
        || log "docker compose down did not finish: project $CLUSTER_PROJECT may be left"
    fi
    [[ -n "$BARE_RM_PID" ]] && wait "$BARE_RM_PID"
    [[ -n "$BARE_CONTAINER" ]] && "${DOCKER[@]}" rm -f "$BARE_CONTAINER" >/dev/null 2>&1
    "${DOCKER[@]}" volume rm -f "$VOLUME" >/dev/null 2>&1
    # A private daemon's temporary data root goes as a whole below; a daemon that was
    # already there, or a kept data root, loses only the images this run made.
    if [[ -z "${OTOC_DOCKER_DATA_ROOT:-}" && -z "$OWN_DATA_ROOT" ]]; then
      [[ -n "$BUILT_IMAGE" ]] && "${DOCKER[@]}" rmi -f "$IMAGE" >/dev/null 2>&1
      [[ -n "$BUILT_PG" ]] && "${DOCKER[@]}" rmi -f postgres:15 >/dev/null 2>&1
      [[ -n "$IMPORTED_BASE" ]] && "${DOCKER[@]}" rmi -f "$BASE_IMAGE" >/dev/null 2>&1
      [[ -n "$BUILT_IMAGE" ]] && "${DOCKER[@]}" image prune -f >/dev/null 2>&1
    fi
  fi
  if [[ -n "$DOCKERD_PID" ]]; then
    log "stopping dockerd (pid $DOCKERD_PID)"
    local children
    children=$(ps -o pid= --ppid "$DOCKERD_PID" 2>/dev/null)   # its containerd
    kill -TERM "$DOCKERD_PID" 2>/dev/null
    for _ in $(seq 1 60); do kill -0 "$DOCKERD_PID" 2>/dev/null || break; sleep 0.5; done
    if kill -0 "$DOCKERD_PID" 2>/dev/null; then
      log "dockerd did not stop in 30 s, killing it"
      kill -KILL "$DOCKERD_PID" $children 2>/dev/null
    fi
    wait "$DOCKERD_PID" 2>/dev/null
  fi
  if [[ -n "$MADE_DOCKER0" ]] && ip link show docker0 >/dev/null 2>&1; then
    ip link delete docker0 2>/dev/null
  fi
  # dockerd leaves its network namespace mounted under the exec root; never recurse
  # into anything that is still mounted.
  unmount_under "$WORK"
  if [[ -n "$OWN_DATA_ROOT" ]]; then
    unmount_under "$OWN_DATA_ROOT" && rm -rf "$OWN_DATA_ROOT"
  fi
  unmount_under "$WORK" && rm -rf "$WORK"
  if ((rc != 0 && FAILED == 0)); then fail "docker/test.sh stopped early (exit $rc)"; fi
  printf 'docker: %d passed, %d failed\n' "$PASSED" "$FAILED"
  log "took $((SECONDS - T0)) s"
  if ((FAILED)); then exit 1; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'log "interrupted"; exit 130' INT TERM

# --------------------------------------------------------------------- prerequisites
apt_install() {
  log "installing $*"
  DEBIAN_FRONTEND=noninteractive timeout 900 apt-get install -y -qq --no-install-recommends \
    -o DPkg::Lock::Timeout=300 "$@" >"$WORK/apt.log" 2>&1 && return 0
  # The lists may be missing or stale on a fresh machine: update once and retry.
  timeout 300 apt-get update -qq -o DPkg::Lock::Timeout=300 >>"$WORK/apt.log" 2>&1
  DEBIAN_FRONTEND=noninteractive timeout 900 apt-get install -y -qq --no-install-recommends \
    -o DPkg::Lock::Timeout=300 "$@" >>"$WORK/apt.log" 2>&1 && return 0
  tail -20 "$WORK/apt.log"
  return 1
}

[[ $(id -u) -eq 0 ]] || log "not root: installing packages and starting dockerd will fail"
need=()
command -v curl >/dev/null || need+=(curl)
command -v python3 >/dev/null || need+=(python3)
((BARE)) && ! command -v git >/dev/null && need+=(git)
if ((${#need[@]})); then apt_install "${need[@]}" || die "install ${need[*]}"; fi

# --------------------------------------------------------------------- docker daemon
# Debian's client matches Debian's daemon; another one on PATH may be newer and lack the
# legacy builder this script uses (DOCKER_BUILDKIT=0: no buildx, nothing to pull).
docker_cli() { if [[ -x /usr/bin/docker ]]; then echo /usr/bin/docker; else command -v docker; fi; }
export DOCKER_BUILDKIT=0

CLI=$(docker_cli || true)
if [[ -n "$CLI" ]] && timeout 20 "$CLI" info >/dev/null 2>&1; then
  DOCKER=("$CLI")
  log "using the Docker daemon that answers at ${DOCKER_HOST:-the default socket}"
else
  command -v dockerd >/dev/null || apt_install docker.io || die "install docker.io"
  CLI=$(docker_cli) || die "no docker client after installing docker.io"
  if [[ -n "${OTOC_DOCKER_DATA_ROOT:-}" ]]; then
    DATA_ROOT=$OTOC_DOCKER_DATA_ROOT
    mkdir -p "$DATA_ROOT"
  else
    DATA_ROOT=$WORK/root
    OWN_DATA_ROOT=$DATA_ROOT
  fi
  reclaim_killed_runs
  # With no dockerd running, what is on docker0 belongs to no running container.
  stale=$(ip -o link show master docker0 2>/dev/null | awk -F': ' '{print $2}' | tr '\n' ' ')
  if [[ -n $stale ]] && ! pgrep -x dockerd >/dev/null; then
    log "docker0 holds interfaces of containers no daemon runs ($stale): deleting docker0"
    ip link delete docker0 || die "ip link delete docker0"
  elif [[ -n $stale ]]; then
    log "docker0 holds interfaces ($stale) and another dockerd runs: addresses may collide"
  fi
  ip link show docker0 >/dev/null 2>&1 || MADE_DOCKER0=1
  SOCK=$WORK/docker.sock
  export DOCKER_HOST=unix://$SOCK
  DOCKER=("$CLI" -H "unix://$SOCK")
  # No iptables rules on the host: the image build uses the host network, and a published
  # loopback port is served by docker-proxy. overlay2 first, vfs if the kernel refuses it.
  for driver in overlay2 vfs; do
    log "starting dockerd (storage driver $driver, log $WORK/dockerd.log)"
    dockerd --data-root "$DATA_ROOT" --exec-root "$WORK/exec" --pidfile "$WORK/dockerd.pid" \
            --host "unix://$SOCK" --storage-driver "$driver" \
            --iptables=false --ip-masq=false --ip-forward=false --userland-proxy=true \
            >>"$WORK/dockerd.log" 2>&1 &
    DOCKERD_PID=$!
    for _ in $(seq 1 60); do
      "${DOCKER[@]}" info >/dev/null 2>&1 && break
      kill -0 "$DOCKERD_PID" 2>/dev/null || break
      sleep 0.5
    done
    if "${DOCKER[@]}" info >/dev/null 2>&1; then break; fi
    log "dockerd did not come up with $driver:"
    tail -5 "$WORK/dockerd.log" | sed 's/^/    /'
    kill -TERM "$DOCKERD_PID" 2>/dev/null; wait "$DOCKERD_PID" 2>/dev/null; DOCKERD_PID=
  done
  [[ -n "$DOCKERD_PID" ]] || die "dockerd did not start (see above)"
  pass "dockerd $("${DOCKER[@]}" version -f '{{.Server.Version}}') started (pid $DOCKERD_PID, $("${DOCKER[@]}" info -f '{{.Driver}}'), cgroup v$("${DOCKER[@]}" info -f '{{.CgroupVersion}}'))"
fi

# ------------------------------------------------------------------------ base image
# The Debian mirror and suites as apt on this machine sees them: "SITE SUITE COMPONENT" lines.
debian_targets() {
  apt-get indextargets --no-release-info --format '$(SITE) $(RELEASE) $(COMPONENT)' \
    'Created-By: Packages' 2>/dev/null | awk '$2 ~ /^bookworm(-updates|-security)?$/' | sort -u
}
# The apt settings that reach them (proxy, validity checks), one file name a line.
apt_settings() {
  local f
  for f in /etc/apt/apt.conf /etc/apt/apt.conf.d/*; do
    [[ -f "$f" ]] && grep -qE 'Proxy|Check-Valid-Until|Check-Date' "$f" && echo "$f"
  done
  return 0
}

# The Debian packages this machine's apt has downloaded already, as a download cache for
# debootstrap and for apt in the bare container: hard links in $WORK/apt-cache, so that
# neither can change or delete the machine's copies. Both take a package from there only
# when its checksum is the one the index names, and download the others; the packages
# installed are the same, only their way here is shorter. OTOC_DOCKER_APT_CACHE=0: none.
APT_CACHE=
apt_cache() {
  [[ -n "$APT_CACHE" ]] && return 0
  [[ ${OTOC_DOCKER_APT_CACHE:-1} == 1 && -d /var/cache/apt/archives ]] || return 1
  mkdir -p "$WORK/apt-cache/partial" || return 1
  find /var/cache/apt/archives -maxdepth 1 -name '*.deb' -print0 \
    | xargs -0 -r cp -l -t "$WORK/apt-cache/" 2>/dev/null \
    || { log "no apt download cache: cannot hard-link /var/cache/apt/archives into $WORK"; rm -rf "$WORK/apt-cache"; return 1; }
  chmod 0777 "$WORK/apt-cache/partial"   # apt downloads as _apt
  APT_CACHE=$WORK/apt-cache
  log "apt download cache: $(find "$APT_CACHE" -maxdepth 1 -name '*.deb' | wc -l) packages from /var/cache/apt/archives"
}

build_base_image() {
  command -v debootstrap >/dev/null || apt_install debootstrap || return 1
  local targets mirror
  targets=$(debian_targets)
  mirror=$(awk '$2 == "bookworm" {print $1; exit}' <<<"$targets")
  [[ -n "$mirror" ]] || { log "no bookworm entry in this machine's apt sources"; return 1; }
  local proxy=
  eval "$(apt-config shell proxy Acquire::http::Proxy)"
  local rootfs=$WORK/rootfs
  log "debootstrap --variant=minbase bookworm from the machine's mirror (log $WORK/debootstrap.log)"
  local cache=()
  apt_cache && cache=(--cache-dir="$APT_CACHE")
  http_proxy=${proxy:-${http_proxy:-}} bg_wait "$WORK/debootstrap.log" timeout 900 \
    debootstrap --variant=minbase "${cache[@]}" bookworm "$rootfs" "$mirror" \
    || { tail -20 "$WORK/debootstrap.log"; return 1; }
  # apt inside the image: the same sources, and the apt settings that reach them
  # (proxy, validity checks), as on this machine.
  awk '{print "deb", $1, $2, $3}' <<<"$targets" >"$rootfs/etc/apt/sources.list"
  local f
  for f in $(apt_settings); do cp "$f" "$rootfs/etc/apt/apt.conf.d/90host-$(basename "$f")"; done
  # Trimmed like Debian's official slim image.
  cat >"$rootfs/etc/dpkg/dpkg.cfg.d/docker" <<'EOF'
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/man/*
path-exclude /usr/share/groff/*
path-exclude /usr/share/info/*
path-exclude /usr/share/lintian/*
path-exclude /usr/share/linda/*
path-exclude /usr/share/locale/*
EOF
  # As in the official image: no fsync per unpacked file (a container's file system is
  # thrown away on a crash anyway); apt installs of many small packages go much faster.
  echo 'force-unsafe-io' >"$rootfs/etc/dpkg/dpkg.cfg.d/docker-apt-speedup"
  cat >"$rootfs/etc/apt/apt.conf.d/docker-clean" <<'EOF'
DPkg::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
APT::Update::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
Dir::Cache::pkgcache "";
Dir::Cache::srcpkgcache "";
EOF
  echo 'Acquire::Languages "none";' >"$rootfs/etc/apt/apt.conf.d/docker-no-languages"
  echo 'Acquire::GzipIndexes "true";' >"$rootfs/etc/apt/apt.conf.d/docker-gzip-indexes"
  printf 'APT::AutoRemove::SuggestsImportant "false";\n' >"$rootfs/etc/apt/apt.conf.d/docker-autoremove-suggests"
  find "$rootfs/usr/share/doc" -mindepth 1 -not -name copyright -not -type d -delete
  rm -rf "$rootfs"/usr/share/{man,groff,info,lintian,linda,locale}/* \
         "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/cache/apt/*.bin \
         "$rootfs"/var/lib/apt/lists/* "$rootfs"/var/log/* "$rootfs"/tmp/*
  : >"$rootfs/etc/machine-id"
  log "importing the root file system as $BASE_IMAGE"
  tar -C "$rootfs" --numeric-owner -c . | "${DOCKER[@]}" import \
      --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
      --change 'CMD ["bash"]' - "$BASE_IMAGE" >/dev/null || return 1
  rm -rf "$rootfs"
  IMPORTED_BASE=1
}

if "${DOCKER[@]}" image inspect "$BASE_IMAGE" >/dev/null 2>&1; then
  log "base image $BASE_IMAGE is there"
else
  t=$SECONDS
  build_base_image || die "build the base image $BASE_IMAGE with debootstrap"
  pass "base image $BASE_IMAGE built with debootstrap and imported ($((SECONDS - t)) s, $("${DOCKER[@]}" image inspect -f '{{.Size}}' "$BASE_IMAGE" | awk '{printf "%.0f MB", $1/1e6}'))"
fi

# --------------------------- in the background: the image, postgres:15, a Compose client
# The image build, a postgres:15 stand-in and the Compose client are downloads first and
# compiling or unpacking then; they start when the bare container's run command has its
# packages and starts compiling, so that their downloads overlap that compile. They must
# end before the README's test command starts there, so that its timing-sensitive tests do
# not share the cores with them. Debian 12 has no Compose v2 plugin (docker compose); its
# docker-compose is 1.29, which reads the same compose files, so that is what gets
# installed where neither is there.
PG_BUILD_PID=
COMPOSE_PID=
IMAGE_BUILD_PID=
IMAGE_BUILD_T0=
if "${DOCKER[@]}" compose version >/dev/null 2>&1; then COMPOSE=("${DOCKER[@]}" compose)
elif command -v docker-compose >/dev/null; then COMPOSE=(docker-compose)
fi
start_background() {
  [[ -n "$IMAGE_BUILD_T0" ]] && return 0
  start_image_build
  if ! ((${#COMPOSE[@]})); then
    apt_install docker-compose >/dev/null &
    COMPOSE_PID=$!
  fi
  if "${DOCKER[@]}" image inspect postgres:15 >/dev/null 2>&1; then
    log "postgres:15 is there"
  else
    log "building a postgres:15 stand-in from Debian's postgresql-15 in the background (log $WORK/pg-build.log)"
    BUILT_PG=1
    ( s=$SECONDS
      "${DOCKER[@]}" build --network host --force-rm --build-arg BASE_IMAGE="$BASE_IMAGE" \
        -t postgres:15 docker/postgres-standin && echo "$((SECONDS - s))" >"$WORK/pg-build.secs"
    ) >"$WORK/pg-build.log" 2>&1 &
    PG_BUILD_PID=$!
  fi
}
finish_background() {  # waits for all three; fails when the image build did
  start_background
  if [[ -n "$COMPOSE_PID" ]]; then
    wait "$COMPOSE_PID"; COMPOSE_PID=
    if command -v docker-compose >/dev/null; then
      COMPOSE=(docker-compose)
      pass "installed Debian's docker-compose ($(docker-compose version --short 2>/dev/null))"
    else
      tail -20 "$WORK/apt.log"; fail "install docker-compose"
    fi
  fi
  if [[ -n "$PG_BUILD_PID" ]]; then
    local pg_rc
    wait "$PG_BUILD_PID"; pg_rc=$?; PG_BUILD_PID=
    if ((pg_rc == 0)); then
      pass "postgres:15 stand-in built from Debian's postgresql-15 ($(cat "$WORK/pg-build.secs") s, in the background)"
    else
      tail -20 "$WORK/pg-build.log"; fail "build the postgres:15 stand-in (docker/postgres-standin)"
    fi
  fi
  finish_image_build
}

# ------------------------------------------------- the README's two commands, bare
# The README's "Two commands", exactly as printed, on a clean clone of HEAD in a container
# made from the bare base image (a debootstrap minbase has no make, compiler, curl, CA
# certificates, git or Node.js), as root. The container gets what the image build gets:
# this machine's Debian sources and the apt settings that reach them, its extra CA
# certificates, its proxy variables, and the host network (the build's way out; the
# machine's network reaches only the package registries). The server listens on a free
# port (OTOC_PORT: the run command stays as printed; 8080 may be taken on this machine).
readme_commands() {  # readme_commands README: the lines of the first block under "## Two commands"
  awk '/^## / {s = ($0 == "## Two commands")} s && /^```/ {if (b) exit; b = 1; next} s && b' "$1" \
    | sed 's/[[:space:]]#.*$//; s/[[:space:]]*$//' | grep -v '^$'
}
stamped() {  # stamped LOG T0: copies stdin to LOG, each line after the seconds since T0
  local line
  while IFS= read -r line; do printf '%4d %s\n' "$((SECONDS - $2))" "$line"; done >"$1"
}
phases() {  # phases LOG END: how long make spent installing, building and after that
  awk -v end="$2" '
    !c && $2 == "cmake" && $3 == "-S" {c = $1}
    !r && c && (($2 == "exec") || ($2 == "cd" && / ctest /)) {r = $1}
    END {if (c && r) printf "setup %d s, cmake %d s, then %d s", c, r - c, end - r; else printf "no make recipe lines seen"}' "$1"
}
cpu_seconds() {  # cpu_seconds CONTAINER: the CPU time its processes used so far (cgroup v2 or v1)
  "${DOCKER[@]}" exec "$1" sh -c 'if [ -r /sys/fs/cgroup/cpu.stat ]; then
      awk "/^usage_usec/ {print int(\$2 / 1e6)}" /sys/fs/cgroup/cpu.stat
    else awk "{print int(\$1 / 1e9)}" /sys/fs/cgroup/cpuacct/cpuacct.usage; fi' 2>/dev/null || echo 0
}
http_code() {  # http_code URL: the status, 000 when nothing answers
  local code
  code=$(curl -s -o /dev/null -w '%{http_code}' --max-time 5 "$1" 2>/dev/null)
  echo "${code:-000}"
}

bare_readme_commands() {
  local head clone=$WORK/clone t0=$SECONDS
  head=$(git rev-parse HEAD) || { fail "git rev-parse HEAD: not a git checkout"; return 1; }
  [[ -z $(git status --porcelain --untracked-files=no) ]] \
    || log "uncommitted changes here are not in the clean clone of HEAD"
  git clone -q --no-local --no-checkout . "$clone" && git -C "$clone" checkout -q --detach "$head" \
    || { fail "clone HEAD ($head) into $clone"; return 1; }
  local cmds
  mapfile -t cmds < <(readme_commands "$clone/README.md")
  if ((${#cmds[@]} != 2)); then
    fail "README.md: its Two commands block has ${#cmds[@]} command lines, not 2: ${cmds[*]}"
    return 1
  fi
  local run_cmd=${cmds[0]} test_cmd=${cmds[1]}
  check ".ci/run runs the README's test command as printed ($test_cmd)" grep -qxF -- "$test_cmd" "$clone/.ci/run"

  local opts=(--network host --shm-size 1g -e CI=true -w /root/otoc -v "$clone:/root/otoc")
  debian_targets | awk '{print "deb", $1, $2, $3}' >"$WORK/bare-sources.list"
  [[ -s "$WORK/bare-sources.list" ]] || { fail "no bookworm entry in this machine's apt sources"; return 1; }
  mkdir -p "$WORK/bare-sources.list.d"
  opts+=(-v "$WORK/bare-sources.list:/etc/apt/sources.list:ro"
         -v "$WORK/bare-sources.list.d:/etc/apt/sources.list.d:ro")
  local f v
  for f in $(apt_settings); do opts+=(-v "$f:/etc/apt/apt.conf.d/90host-$(basename "$f"):ro"); done
  # ca-certificates, once setup installs it, adds them to /etc/ssl/certs like on this machine.
  [[ -d /usr/local/share/ca-certificates ]] \
    && opts+=(-v /usr/local/share/ca-certificates:/usr/local/share/ca-certificates:ro)
  for v in http_proxy https_proxy no_proxy HTTP_PROXY HTTPS_PROXY NO_PROXY NODE_EXTRA_CA_CERTS; do
    [[ -n "${!v:-}" ]] && opts+=(-e "$v=${!v}")
  done
  if apt_cache; then
    echo 'Dir::Cache::Archives "/var/cache/apt-host/";' >"$WORK/apt-cache.conf"
    opts+=(-v "$APT_CACHE:/var/cache/apt-host" -v "$WORK/apt-cache.conf:/etc/apt/apt.conf.d/90host-cache:ro")
    log "bare container: this machine's apt download cache as its own ($APT_CACHE)"
  fi
  local port
  port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])') \
    || { fail "find a free port"; return 1; }
  opts+=(-e "OTOC_PORT=$port")

  local name=otoc-bare-$$
  "${DOCKER[@]}" run -d --name "$name" "${opts[@]}" "$BASE_IMAGE" sleep infinity >/dev/null \
    || { fail "start a container from $BASE_IMAGE"; return 1; }
  BARE_CONTAINER=$name
  if "${DOCKER[@]}" exec "$name" sh -c 'command -v make || command -v cc || command -v node' >/dev/null; then
    fail "the container from $BASE_IMAGE is not bare: it has make, cc or node"
    return 1
  fi

  # The run command, in its own session so that a Ctrl-C (SIGINT to its process group)
  # reaches make and the server as it would from a terminal.
  local t=$SECONDS code=000 run_s rc
  log "bare container: '$run_cmd' until http://127.0.0.1:$port/api/v1/health answers (log $WORK/bare-run.log)"
  "${DOCKER[@]}" exec "$name" setsid -w bash -c 'echo $$ >/tmp/readme-run.pid; exec bash -c "$1"' _ "$run_cmd" \
    > >(stamped "$WORK/bare-run.log" "$t") 2>&1 &
  BG=$!
  while ((SECONDS - t < BARE_TIMEOUT)); do
    # The run command has its packages once make runs cmake.
    grep -q '^ *[0-9]* cmake -S' "$WORK/bare-run.log" 2>/dev/null && start_background
    code=$(http_code "http://127.0.0.1:$port/api/v1/health")
    [[ $code == 200 ]] && break
    kill -0 "$BG" 2>/dev/null || break
    sleep 2
  done
  run_s=$((SECONDS - t))
  local cpu
  cpu=$(cpu_seconds "$name")
  if [[ $code == 200 ]]; then
    pass "bare Debian 12: '$run_cmd' serves /api/v1/health after $run_s s, CPU $cpu s ($(phases "$WORK/bare-run.log" "$run_s"))"
    check "bare Debian 12: '$run_cmd' serves the dashboard at /" \
      test "$(http_code "http://127.0.0.1:$port/")" = 200
  elif kill -0 "$BG" 2>/dev/null; then
    fail "bare Debian 12: '$run_cmd': no answer from /api/v1/health within $BARE_TIMEOUT s"
  else
    fail "bare Debian 12: '$run_cmd' ended after $run_s s without serving /api/v1/health"
  fi
  if kill -0 "$BG" 2>/dev/null; then
    "${DOCKER[@]}" exec "$name" bash -c 'kill -INT -- "-$(</tmp/readme-run.pid)"' \
      || log "could not send SIGINT to the process group of '$run_cmd'"
    local stopped= until=$((SECONDS + 30))
    while ((SECONDS < until)); do
      if ! kill -0 "$BG" 2>/dev/null && [[ $(http_code "http://127.0.0.1:$port/api/v1/health") == 000 ]]; then
        stopped=1; break
      fi
      sleep 0.5
    done
    check "bare Debian 12: Ctrl-C stops '$run_cmd' and its server within 30 s" test -n "$stopped"
    kill -TERM "$BG" 2>/dev/null
  fi
  wait "$BG" 2>/dev/null; BG=
  [[ $code == 200 ]] || { tail -30 "$WORK/bare-run.log"; return 1; }

  # What runs in the background (started with the run command's compile) ends first.
  finish_background
  if [[ $BARE_TEST != 1 ]]; then
    log "OTOC_DOCKER_BARE_TEST=0: '$test_cmd' is not run in the bare container"
    "${DOCKER[@]}" rm -f "$name" >/dev/null 2>&1 &
    BARE_RM_PID=$!
    BARE_CONTAINER=
    log "README commands in the bare container: run $run_s s to /api/v1/health; stage $((SECONDS - t0)) s"
    return 0
  fi
  # The test command, to the end; CI=true in the container, so a missing browser fails.
  t=$SECONDS
  log "bare container: '$test_cmd' (log $WORK/bare-test.log)"
  local stamp stamp_pid
  exec {stamp}> >(stamped "$WORK/bare-test.log" "$t")
  stamp_pid=$!
  bg_wait "/dev/fd/$stamp" timeout "$BARE_TIMEOUT" "${DOCKER[@]}" exec "$name" bash -c "$test_cmd"
  rc=$?
  exec {stamp}>&-
  wait "$stamp_pid" 2>/dev/null
  local test_s=$((SECONDS - t)) summary node
  cpu=$(($(cpu_seconds "$name") - cpu))
  summary=$(grep -oE '[0-9]+% tests passed, [0-9]+ tests failed out of [0-9]+' "$WORK/bare-test.log" | tail -1)
  node=$("${DOCKER[@]}" exec "$name" node --version 2>/dev/null)
  if ((rc == 0)) && [[ $summary == "100% tests passed, 0 tests failed out of "* ]]; then
    pass "bare Debian 12: '$test_cmd' passes in $test_s s, CPU $cpu s: ${summary#100% }, Node.js ${node:-?} ($(phases "$WORK/bare-test.log" "$test_s"))"
  else
    grep -E 'Failed|\*\*\*|Not Run|Error' "$WORK/bare-test.log" | tail -20
    tail -30 "$WORK/bare-test.log"
    fail "bare Debian 12: '$test_cmd' (exit $rc$( ((rc == 124)) && echo ": timed out after $BARE_TIMEOUT s") in $test_s s; ${summary:-no CTest summary})"
  fi
  # Removing its packages and build takes a while: done while the image builds.
  "${DOCKER[@]}" rm -f "$name" >/dev/null 2>&1 &
  BARE_RM_PID=$!
  BARE_CONTAINER=
  log "README commands in the bare container: run $run_s s to /api/v1/health, test $test_s s; stage $((SECONDS - t0)) s"
}

# ------------------------------------------------------------------ the image build
start_image_build() {
  # The dashboard's npm package comes from the build context (scripts/setup.sh puts it there).
  if [[ -f static/package.json && ! -f static/node_modules/uplot/dist/uPlot.iife.min.js ]]; then
    log "static/node_modules missing: running scripts/setup.sh"
    scripts/setup.sh >"$WORK/setup.log" 2>&1 || { tail -20 "$WORK/setup.log"; die "scripts/setup.sh"; }
  fi
  IMAGE_BUILD_T0=$SECONDS
  log "building $IMAGE from docker/Dockerfile in the background (log $WORK/build.log)"
  BUILT_IMAGE=1
  # Each line of the build log gets the seconds since the build started, for the summary.
  ( t=$SECONDS
    timeout "$BUILD_TIMEOUT" "${DOCKER[@]}" build --network host --force-rm \
        --build-arg BASE_IMAGE="$BASE_IMAGE" --build-arg RUN_TESTS="$RUN_TESTS" \
        --build-arg OTOC_COMMIT="$(git rev-parse HEAD 2>/dev/null || echo unknown)" \
        -f docker/Dockerfile -t "$IMAGE" . 2>&1 \
      | while IFS= read -r line; do printf '%4d %s\n' "$((SECONDS - t))" "$line"; done >"$WORK/build.log"
    echo "${PIPESTATUS[0]}" >"$WORK/build.rc"
  ) &
  IMAGE_BUILD_PID=$!
}
finish_image_build() {  # waits for the image build once; fails when it did
  [[ -n "$IMAGE_BUILD_PID" ]] || return "${IMAGE_BUILD_RC:-0}"
  local waited=$SECONDS
  wait "$IMAGE_BUILD_PID"; IMAGE_BUILD_PID=
  IMAGE_BUILD_RC=$(cat "$WORK/build.rc" 2>/dev/null || echo 1)
  # The slowest steps, and what the unit tests said.
  awk '$2 == "Step" {if (step != "") printf "%5d s  %s\n", $1 - start, step; start = $1; step = substr($0, 6, 90)}
       END {if (step != "") printf "%5d s  %s\n", $1 - start, step}' "$WORK/build.log" \
    | sort -rn | head -6 | sed 's/^/    /'
  grep -E 'tests passed|tests failed|Total Test time|runtime packages:|unity build failed' "$WORK/build.log" | cut -c6- | sed 's/^/    /'
  local took=$(( $(tail -1 "$WORK/build.log" | awk '{print $1}') + 0 ))
  if ((IMAGE_BUILD_RC == 0)); then
    pass "image $IMAGE built ($took s, in the background; waited $((SECONDS - waited)) s for it)"
  else
    tail -60 "$WORK/build.log"
    fail "docker build (exit $IMAGE_BUILD_RC$( ((IMAGE_BUILD_RC == 124)) && echo ": timed out after $BUILD_TIMEOUT s"))"
    return 1
  fi
}

if ((BARE)); then
  bare_readme_commands
else
  log "OTOC_DOCKER_BARE=0: the README's commands are not run in a bare container"
fi

# ----------------------------------------------------------------------------- image
finish_background || exit 1

# ----------------------------------------------------------------------- compose file
if ((${#COMPOSE[@]})); then
  if out=$("${COMPOSE[@]}" -f docker/compose.yaml config 2>&1); then
    check "docker/compose.yaml is valid and publishes on loopback by default" \
      grep -q '127.0.0.1:8080:8080' <<<"$out"
  else
    fail "docker/compose.yaml: $out"
  fi
else
  fail "no Compose client: docker/compose.yaml not checked"
fi

size=$("${DOCKER[@]}" image inspect -f '{{.Size}}' "$IMAGE")
size_mb=$(awk -v s="$size" 'BEGIN {printf "%.1f", s/1e6}')
check "image size $size_mb MB < 150 MB" test "$size" -lt 150000000
user=$("${DOCKER[@]}" image inspect -f '{{.Config.User}}' "$IMAGE")
check "image runs as a non-root user ($user)" test -n "$user" -a "${user%%:*}" != root -a "${user%%:*}" != 0
exposed=$("${DOCKER[@]}" image inspect -f '{{json .Config.ExposedPorts}}' "$IMAGE")
check "image exposes 8080/tcp ($exposed)" grep -q 8080/tcp <<<"$exposed"

# ---------------------------------------------------------------------- run and solve
http() {  # http METHOD PATH [BODY-FILE] -> prints the status; body in $WORK/body
  local args=(-s -o "$WORK/body" -w '%{http_code}' --max-time 10 -X "$1")
  [[ -n "${3:-}" ]] && args+=(-H 'Content-Type: application/json' --data-binary "@$3")
  curl "${args[@]}" "http://$ADDR$2" 2>/dev/null || echo 000
}
json() {  # json EXPR < file: prints EXPR evaluated on the JSON document `d`
  python3 -c 'import json,sys; d=json.load(sys.stdin); v=eval(sys.argv[1]); print(v if not isinstance(v,(dict,list)) else json.dumps(v))' "$1"
}
start_container() {  # start_container NAME: runs the image on the volume, sets ADDR
  "${DOCKER[@]}" run -d --name "$1" -p 127.0.0.1::8080 -v "$VOLUME:/var/lib/otoc" \
      --health-interval 2s --health-start-period 20s "$IMAGE" >/dev/null || return 1
  CONTAINERS+=("$1")
  wait_ready "$1"
}
wait_ready() {  # wait_ready NAME: sets ADDR, waits for /api/v1/health and the health check
  ADDR=$("${DOCKER[@]}" port "$1" 8080/tcp | grep -m1 '^127\.0\.0\.1:') || return 1
  local i code=000
  for i in $(seq 1 60); do
    code=$(http GET /api/v1/health)
    [[ $code == 200 ]] && break
    [[ $("${DOCKER[@]}" inspect -f '{{.State.Running}}' "$1") == true ]] || { log "container $1 exited"; return 1; }
    sleep 0.5
  done
  [[ $code == 200 ]] || { log "GET /api/v1/health: $code"; return 1; }
  local health
  for i in $(seq 1 30); do
    health=$("${DOCKER[@]}" inspect -f '{{.State.Health.Status}}' "$1")
    [[ $health == healthy ]] && return 0
    sleep 1
  done
  log "docker health status: $health"; return 1
}

"${DOCKER[@]}" volume create "$VOLUME" >/dev/null || die "docker volume create"
check "container starts on a named volume and turns healthy" start_container "$NAME" \
  || abort "container did not become healthy"
log "server published at http://$ADDR (loopback only)"

uid=$("${DOCKER[@]}" exec "$NAME" id -u)
check "server runs as uid $uid, not root" test "$uid" != 0
pid1=$("${DOCKER[@]}" exec "$NAME" cat /proc/1/comm)
check "otoc-server is PID 1 in the container ($pid1)" test "$pid1" = otoc-server
check "the dashboard is served at /" test "$(http GET /)" = 200
check "uPlot is served from static/node_modules" test "$(http GET /node_modules/uplot/dist/uPlot.iife.min.js)" = 200

code=$(http GET /api/v1/presets/fig4a)
[[ $code == 200 ]] || die "GET /api/v1/presets/fig4a: $code $(head -c 300 "$WORK/body")"
json 'd["spec"] if isinstance(d, dict) and "spec" in d else d' <"$WORK/body" >"$WORK/spec.json" \
  || die "fig4a preset is not JSON"
code=$(http POST /api/v1/jobs "$WORK/spec.json")
check "POST /api/v1/jobs with fig4a answers 202 (got $code)" test "$code" = 202 \
  || abort "submit: $(head -c 500 "$WORK/body")"
JOB=$(json 'd["id"]' <"$WORK/body") || die "no id in $(head -c 300 "$WORK/body")"
log "job $JOB submitted"

wait_job() {  # wait_job ID: polls until a final status, prints it
  local status= i
  for i in $(seq 1 600); do
    [[ $(http GET "/api/v1/jobs/$1") == 200 ]] && status=$(json 'd["status"]' <"$WORK/body")
    case $status in succeeded|failed|cancelled) break ;; esac
    sleep 0.5
  done
  echo "${status:-unknown}"
}
t=$SECONDS
status=$(wait_job "$JOB")
check "job $JOB succeeded in $((SECONDS - t)) s (status $status)" test "$status" = succeeded \
  || abort "job detail: $(head -c 500 "$WORK/body")"

check_J() {  # check_J WHEN
  local code J
  code=$(http GET "/api/v1/jobs/$JOB/result")
  J=$( [[ $code == 200 ]] && json 'd["J"]' <"$WORK/body")
  check "$1: result J=${J:-none} within 0.5% of $EXPECTED_J" \
    python3 -c 'import sys; J=float(sys.argv[1]); e=float(sys.argv[2]); sys.exit(abs(J-e) > 0.005*e)' \
    "${J:-nan}" "$EXPECTED_J"
}
check_J "first run"

# ---------------------------------------------------------- restart: the job is kept
# A long solve (fig2a with many small steps) is running when docker stop sends SIGTERM:
# the server's grace period must fit in docker stop's default 10 s, and the job must be
# queued again, not lost.
LONG=
code=$(http GET /api/v1/presets/fig2a)
if [[ $code == 200 ]] && json 'dict(d["spec"], solver=dict(d["spec"]["solver"], iterations=5000, dt=0.001))' \
       <"$WORK/body" >"$WORK/long.json" && [[ $(http POST /api/v1/jobs "$WORK/long.json") == 202 ]]; then
  LONG=$(json 'd["id"]' <"$WORK/body")
  for _ in $(seq 1 40); do
    [[ $(http GET "/api/v1/jobs/$LONG") == 200 && $(json 'd["status"]' <"$WORK/body") == running ]] && break
    sleep 0.5
  done
  check "a long job $LONG is running before docker stop" \
    test "$(json 'd["status"]' <"$WORK/body")" = running
else
  fail "submit a long fig2a job (GET preset: $code)"
fi
t=$SECONDS
"${DOCKER[@]}" stop "$NAME" >/dev/null
took=$((SECONDS - t))
exit_code=$("${DOCKER[@]}" inspect -f '{{.State.ExitCode}}' "$NAME")
check "docker stop: SIGTERM ends the server cleanly within the default 10 s (exit $exit_code in $took s)" \
  test "$exit_code" = 0 -a "$took" -le 10
"${DOCKER[@]}" start "$NAME" >/dev/null
check "container restarts and turns healthy" wait_ready "$NAME" || abort "restart"
check "after restart the job is still there" test "$(http GET "/api/v1/jobs/$JOB")" = 200
status=$(json 'd["status"]' <"$WORK/body")
check "after restart the job is $status" test "$status" = succeeded
check_J "after restart"
if [[ -n "$LONG" ]]; then
  code=$(http GET "/api/v1/jobs/$LONG")
  status=$( [[ $code == 200 ]] && json 'd["status"]' <"$WORK/body")
  check "after restart the interrupted job is back in the queue (${status:-HTTP $code})" \
    grep -qxE 'queued|running' <<<"${status:-none}"
  code=$(http DELETE "/api/v1/jobs/$LONG")
  check "the interrupted job can be cancelled (DELETE: $code)" grep -qxE '200|202|204' <<<"$code"
fi

# A new container on the same volume: the job lives in the volume, not the container.
"${DOCKER[@]}" rm -f "$NAME" >/dev/null
check "a new container on the same volume turns healthy" start_container "$NAME-2" || abort "second container"
check "the new container has the job" test "$(http GET "/api/v1/jobs/$JOB")" = 200
check_J "new container, same volume"

log "image $IMAGE: $size_mb MB"

# ------------------------------------------------------ cluster: compose.cluster.yaml
# PostgreSQL, one API node and two worker nodes from docker/compose.cluster.yaml, with
# the image just built; 50 jobs submitted to the API node; one worker container killed
# (SIGKILL, not restarted) while both workers run jobs: every job must still succeed,
# the killed worker's jobs re-run by the other once their leases expire.
CLUSTER_CMD=()   # the Compose command line with the cluster's settings, set by cluster_test
cluster_compose() { "${CLUSTER_CMD[@]}" "$@"; }
cluster_job_statuses() {  # "STATUS ATTEMPTS" for each id in $WORK/cluster-ids, one request
  if [[ $(http GET "/api/v1/jobs?limit=1000") != 200 ]]; then echo "unreachable ?"; return; fi
  python3 -c 'import json, sys
jobs = {j["id"]: j for j in json.load(open(sys.argv[1]))["jobs"]}
for id in open(sys.argv[2]).read().split():
    j = jobs.get(id, {})
    print(j.get("status", "missing"), j.get("attempts", "?"))' "$WORK/body" "$WORK/cluster-ids"
}
pg_stats() {  # one line: commits, rows inserted, updated, deleted, WAL bytes so far
  cluster_compose exec -T postgres psql -qAtX -U otoc -d otoc -F ' ' -c \
    "SELECT xact_commit, tup_inserted, tup_updated, tup_deleted,
            pg_wal_lsn_diff(pg_current_wal_lsn(), '0/0')::bigint
       FROM pg_stat_database WHERE datname = current_database()"
}
pg_per_job() {  # pg_per_job BEFORE AFTER N: the differences of pg_stats + pg_cpu_ms, per job
  local c0 i0 u0 d0 w0 p0 c1 i1 u1 d1 w1 p1
  read -r c0 i0 u0 d0 w0 p0 <<<"$1"
  read -r c1 i1 u1 d1 w1 p1 <<<"$2"
  [[ -n "$p0" && -n "$p1" ]] || { echo "no statistics"; return; }
  awk -v n="$3" -v c=$((c1 - c0)) -v i=$((i1 - i0)) -v u=$((u1 - u0)) -v d=$((d1 - d0)) \
      -v w=$((w1 - w0)) -v p=$((p1 - p0)) \
    'BEGIN {printf "%.1f commits, %.1f rows inserted, %.1f updated, %.1f deleted, %.1f kB WAL, %.1f ms CPU of PostgreSQL", c/n, i/n, u/n, d/n, w/n/1e3, p/n}'
}
pg_cpu_ms() {  # the CPU time PostgreSQL's processes used so far, in ms (cgroup v2 or v1)
  cluster_compose exec -T postgres sh -c 'if [ -r /sys/fs/cgroup/cpu.stat ]; then
      awk "/^usage_usec/ {print int(\$2 / 1e3)}" /sys/fs/cgroup/cpu.stat
    else awk "{print int(\$1 / 1e6)}" /sys/fs/cgroup/cpuacct/cpuacct.usage; fi' 2>/dev/null
}
cluster_test() {
  local t=$SECONDS
  CLUSTER_PROJECT=otoc-cluster-$$
  CLUSTER_LEASE=5
  CLUSTER_PORT=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])') \
    || { fail "find a free port"; return 1; }
  CLUSTER_CMD=(env OTOC_IMAGE="$IMAGE" OTOC_CLUSTER_ENV="$WORK/cluster.env"
               OTOC_PUBLISH="127.0.0.1:$CLUSTER_PORT" OTOC_LEASE_SECONDS="$CLUSTER_LEASE"
               OTOC_WORKERS=2 "${COMPOSE[@]}" -p "$CLUSTER_PROJECT" -f docker/compose.cluster.yaml)
  printf 'POSTGRES_PASSWORD=%s\n' "$(head -c 18 /dev/urandom | base64 | tr '+/' '-_')" >"$WORK/cluster.env"
  if ! out=$(cluster_compose config 2>&1); then fail "docker/compose.cluster.yaml: $out"; return 1; fi
  check "docker/compose.cluster.yaml is valid: postgres:15, named volume, api publishes on loopback" \
    python3 -c 'import sys, yaml
c = yaml.safe_load(sys.stdin)
s = c["services"]
assert s["postgres"]["image"] == "postgres:15", s["postgres"]["image"]
assert "otoc-pg" in c["volumes"]
assert any(str(p).startswith("127.0.0.1:") or "127.0.0.1" in str(p) for p in s["api"]["ports"]), s["api"]["ports"]
assert "ports" not in s["worker"]
for n in ("api", "worker"):
    assert s[n]["depends_on"]["postgres"]["condition"] == "service_healthy", n' <<<"$out" || return 1

  log "cluster: compose up with 2 workers (lease ${CLUSTER_LEASE} s, log $WORK/cluster-up.log)"
  CLUSTER_UP=1
  if ! bg_wait "$WORK/cluster-up.log" timeout 240 "${CLUSTER_CMD[@]}" up -d --scale worker=2; then
    tail -20 "$WORK/cluster-up.log"
    fail "cluster: docker compose up"
    return 1
  fi
  ADDR=127.0.0.1:$CLUSTER_PORT
  local code=000 i
  for i in $(seq 1 90); do
    code=$(http GET /api/v1/health)
    [[ $code == 200 ]] && break
    sleep 1
  done
  check "cluster: the API node answers /api/v1/health on the published port ($code, $((SECONDS - t)) s after up)" \
    test "$code" = 200 || return 1
  local workers=() w
  mapfile -t workers < <(cluster_compose ps -q worker)
  check "cluster: two worker containers (${#workers[@]})" test "${#workers[@]}" = 2 || return 1
  # Every node healthy by the image's own health check, the database by pg_isready.
  local ids=() health
  mapfile -t ids < <(cluster_compose ps -q)
  for i in $(seq 1 60); do
    health=$(for c in "${ids[@]}"; do "${DOCKER[@]}" inspect -f '{{.State.Health.Status}}' "$c"; done | sort | uniq -c | xargs)
    [[ $health == "${#ids[@]} healthy" ]] && break
    sleep 1
  done
  check "cluster: all ${#ids[@]} containers healthy ($health)" test "$health" = "${#ids[@]} healthy" || return 1
  local nodes=none
  for i in $(seq 1 20); do
    [[ $(http GET /api/v1/nodes) == 200 ]] \
      && nodes=$(json '" ".join(sorted(n.get("role", "?") for n in d["nodes"]))' <"$WORK/body")
    [[ $nodes == "api worker worker" ]] && break
    sleep 0.5
  done
  check "cluster: GET /api/v1/nodes lists the live nodes by role ($nodes)" test "$nodes" = "api worker worker"

  # Jobs long by construction, so that each worker node's solver threads are busy when one
  # node is killed: fig2a over a horizon of 3000 at dt = 0.01 with an Armijo alpha of 1e-300
  # (the line search never stalls), 12 iterations, 1.3 s of solve on an idle core. Jobs of
  # fig4a on a finer grid took half a second on a loaded machine, and on an idle one all 50
  # had ended before the check below could see both nodes running.
  [[ $(http GET /api/v1/presets/fig4a) == 200 ]] || { fail "cluster: GET /api/v1/presets/fig4a"; return 1; }
  cp "$WORK/body" "$WORK/fig4a-preset.json"
  [[ $(http GET /api/v1/presets/fig2a) == 200 ]] || { fail "cluster: GET /api/v1/presets/fig2a"; return 1; }
  json 'dict(d["spec"], horizon=3000, solver=dict(d["spec"]["solver"], iterations=12, dt=0.01, alpha=1e-300))' \
    <"$WORK/body" >"$WORK/cluster-spec.json" || { fail "cluster: fig2a preset"; return 1; }
  local before after n=50 start=$SECONDS
  before="$(pg_stats) $(pg_cpu_ms)"
  : >"$WORK/cluster-ids"
  for i in $(seq 1 $n); do
    code=$(http POST /api/v1/jobs "$WORK/cluster-spec.json")
    [[ $code == 202 ]] || { fail "cluster: POST /api/v1/jobs ($i of $n): $code $(head -c 300 "$WORK/body")"; return 1; }
    json 'd["id"]' <"$WORK/body" >>"$WORK/cluster-ids"
  done
  pass "cluster: $n jobs submitted to the API node"
  # Both workers busy: as many running as their solver threads, then kill the first.
  local running=0
  for i in $(seq 1 120); do
    running=$(cluster_job_statuses | grep -c '^running ')
    ((running >= 4)) && break
    sleep 0.5
  done
  check "cluster: both worker nodes run jobs before the kill ($running running)" test "$running" -ge 4 \
    || { cluster_job_statuses | awk '{print $1}' | sort | uniq -c | xargs; return 1; }
  local victim=${workers[0]}
  "${DOCKER[@]}" update --restart=no "$victim" >/dev/null
  "${DOCKER[@]}" kill "$victim" >/dev/null
  check "cluster: docker kill of worker ${victim:0:12} (not restarted)" \
    test "$("${DOCKER[@]}" inspect -f '{{.State.Running}}' "$victim")" = false
  local statuses final
  for i in $(seq 1 240); do
    statuses=$(cluster_job_statuses)
    final=$(grep -cE '^(succeeded|failed|cancelled) ' <<<"$statuses")
    ((final == n)) && break
    sleep 1
  done
  local summary
  summary=$(awk '{print $1}' <<<"$statuses" | sort | uniq -c | xargs)
  check "cluster: every one of the $n jobs succeeded after the kill ($summary, $((SECONDS - start)) s)" \
    test "$(grep -c '^succeeded ' <<<"$statuses")" = "$n"
  local rerun
  rerun=$(awk '$2 ~ /^[0-9]+$/ && $2 > 1' <<<"$statuses" | wc -l)
  check "cluster: the killed worker's jobs ran again elsewhere ($rerun jobs took a second attempt)" \
    test "$rerun" -ge 1
  log "cluster: the database per job over the run ($((SECONDS - start)) s, kill and re-runs included): $(pg_per_job "$before" "$(pg_stats) $(pg_cpu_ms)" "$n")"

  # The database's work per job without a kill, for the README's ceiling: 50 fig4a jobs
  # as the preset has them (20 iterations, a small result) on the remaining worker.
  json 'd["spec"]' <"$WORK/fig4a-preset.json" >"$WORK/cluster-fig4a.json"
  : >"$WORK/cluster-ids"
  before="$(pg_stats) $(pg_cpu_ms)"
  start=$SECONDS
  for i in $(seq 1 $n); do
    [[ $(http POST /api/v1/jobs "$WORK/cluster-fig4a.json") == 202 ]] && json 'd["id"]' <"$WORK/body" >>"$WORK/cluster-ids"
  done
  for i in $(seq 1 120); do
    statuses=$(cluster_job_statuses)
    (($(grep -cE '^(succeeded|failed|cancelled) ' <<<"$statuses") == n)) && break
    sleep 1
  done
  check "cluster: $n fig4a jobs succeeded ($((SECONDS - start)) s)" test "$(grep -c '^succeeded ' <<<"$statuses")" = "$n"
  log "cluster: the database per fig4a job: $(pg_per_job "$before" "$(pg_stats) $(pg_cpu_ms)" "$n")"
  log "cluster: compose down -v"
  if timeout 120 "${CLUSTER_CMD[@]}" down -v --timeout 5 >"$WORK/cluster-down.log" 2>&1; then
    CLUSTER_UP=
    check "cluster: compose down -v leaves no volume" \
      test -z "$("${DOCKER[@]}" volume ls -q --filter "name=${CLUSTER_PROJECT}_")"
  else
    fail "cluster: docker compose down -v"; tail -10 "$WORK/cluster-down.log"
  fi
  log "cluster stage: $((SECONDS - t)) s"
}

if ! "${DOCKER[@]}" image inspect postgres:15 >/dev/null 2>&1; then
  fail "cluster: no postgres:15 image"
elif ! ((${#COMPOSE[@]})); then
  fail "cluster: no Compose client (docker compose or docker-compose)"
else
  cluster_test
fi
