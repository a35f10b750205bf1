#!/usr/bin/env bash
# Docker for the container checks, on a Debian 12 machine as root, with no Docker
# installation and no image registry:
#   docker/provision.sh daemon DIR   installs what is missing (Debian's docker.io,
#                                    debootstrap, docker-compose 1.29, jq, curl, git),
#                                    starts a private dockerd unless one already answers,
#                                    makes the base image by debootstrap when it is absent;
#                                    writes DIR/env for the checks to source
#   docker/provision.sh standin DIR  a postgres:15 stand-in from Debian's postgresql-15,
#                                    when that tag is absent, on DIR's daemon
#   docker/provision.sh up DIR       both
#   docker/provision.sh down DIR     stops that dockerd and removes DIR, mounts first
# DIR must not exist yet and must match /tmp/otoc-docker.*: `up` reclaims what runs killed
# before their `down` left under that pattern (mounts, a data root, their containers'
# processes, their bridge and iptables rule, and veths that older runs left on docker0:
# a stale veth keeps its address, and a new container given the same address answers
# its published port with resets).
#
# Environment: BASE_IMAGE (default debian:bookworm-slim), OTOC_DOCKER_DATA_ROOT (a kept
# data root: base image and build cache survive `down`), OTOC_DOCKER_APT_CACHE=0 (do not
# offer this machine's downloaded packages to debootstrap and the bare container).
set -euo pipefail
cd "$(dirname "$0")/.."
usage="usage: docker/provision.sh up|daemon|standin|down DIR"
cmd=${1:?$usage}
dir=${2:?$usage}
[[ $dir == /tmp/otoc-docker.* && $dir != */../* ]] || { echo "provision: DIR must be /tmp/otoc-docker.*" >&2; exit 2; }
BASE_IMAGE=${BASE_IMAGE:-debian:bookworm-slim}
log() { printf 'provision: %s\n' "$*" >&2; }

# ------------------------------------------------------------------------------ down
unmount_under() {  # unmounts everything below $1; fails if anything stays
  local m
  for m in $(awk -v d="$1/" 'index($2, d) == 1 {print $2}' /proc/mounts | sort -r); do
    umount "$m" 2>/dev/null || umount -l "$m" 2>/dev/null || true
  done
  ! awk -v d="$1/" 'index($2, d) == 1 {found = 1} END {exit !found}' /proc/mounts
}
pids_of() {  # the processes whose command line names $1 (a run's containerd and shims)
  local p
  for p in /proc/[0-9]*; do
    { tr '\0' ' ' <"$p/cmdline"; } 2>/dev/null | grep -qF -- "$1/" && echo "${p#/proc/}"
  done
  return 0
}
stop_pid() {  # stop_pid PID SECONDS: SIGTERM, then SIGKILL after SECONDS
  kill -TERM "$1" 2>/dev/null || return 0
  for _ in $(seq 1 $(($2 * 5))); do kill -0 "$1" 2>/dev/null || return 0; sleep 0.2; done
  log "pid $1 did not stop in $2 s: SIGKILL"
  kill -KILL "$1" 2>/dev/null || true
}
stale_veths() {  # veths on docker0 while no dockerd runs belong to no live container
  pgrep -x dockerd >/dev/null && return 0
  ip -o link show master docker0 2>/dev/null | awk -F': ' '{sub(/@.*/, "", $2); print $2}'
}
way_out() {  # way_out add|delete DIR: the run's bridge's route out, as DIR/nat records it
  local d=$2 rule others
  if [[ $1 == add ]]; then
    local br tag=${d##*/} subnet
    br=$(cat "$d/bridge") && subnet=$(cat "$d/subnet") || return
    # The value before any run at once with this one set it: the last to go restores it.
    { cat /tmp/otoc-docker.*/ip_forward 2>/dev/null || cat /proc/sys/net/ipv4/ip_forward; } | head -1 >"$d/ip_forward.new"
    mv "$d/ip_forward.new" "$d/ip_forward"
    echo "-t nat -I POSTROUTING -s $subnet ! -o $br -m comment --comment $tag -j MASQUERADE" >"$d/nat"
    # Only where forwarding is refused by default (a host firewall, an earlier Docker).
    if [[ $(iptables -S FORWARD | head -1) != '-P FORWARD ACCEPT' ]]; then
      echo "-I FORWARD -i $br ! -o $br -m comment --comment $tag -j ACCEPT" >>"$d/nat"
      echo "-I FORWARD -o $br -m conntrack --ctstate RELATED,ESTABLISHED -m comment --comment $tag -j ACCEPT" >>"$d/nat"
    fi
    while read -r rule; do
      iptables $rule || { log "iptables $rule failed"; return 1; }
    done <"$d/nat"
    echo 1 >/proc/sys/net/ipv4/ip_forward
    return
  fi
  [[ -f $d/nat ]] || return 0
  while read -r rule; do iptables ${rule/ -I / -D } 2>/dev/null || true; done <"$d/nat"
  rm -f "$d/nat"
  # Forwarding back as it was, unless another run still routes through it.
  others=$(ls /tmp/otoc-docker.*/nat 2>/dev/null | grep -vc "^$d/" || true)
  if [[ -f $d/ip_forward ]] && ((others == 0)); then cat "$d/ip_forward" >/proc/sys/net/ipv4/ip_forward; fi
}
teardown() {  # teardown DIR: what `down` does, also for a killed run's DIR
  local d=$1 pid p
  pid=$(cat "$d/dockerd.pid" 2>/dev/null || true)
  if [[ -n $pid && $(cat "/proc/$pid/comm" 2>/dev/null) == dockerd ]]; then
    DOCKER_HOST=unix://$d/docker.sock timeout 60 /usr/bin/docker ps -aq 2>/dev/null \
      | xargs -r env DOCKER_HOST="unix://$d/docker.sock" timeout 60 /usr/bin/docker rm -f >/dev/null 2>&1 || true
    stop_pid "$pid" 30
  fi
  for p in $(pids_of "$d"); do stop_pid "$p" 5; done
  for p in $(stale_veths); do ip link delete "$p" 2>/dev/null || true; done
  [[ -f $d/bridge ]] && ip link delete "$(cat "$d/bridge")" 2>/dev/null
  way_out delete "$d"
  if unmount_under "$d"; then rm -rf "$d"; else log "left $d: something is still mounted under it"; return 1; fi
}
if [[ $cmd == down ]]; then
  [[ -d $dir ]] || exit 0
  teardown "$dir"
  exit
fi
standin() {
  . "$dir/env"
  /usr/bin/docker image inspect postgres:15 >/dev/null 2>&1 && return
  local t=$SECONDS
  /usr/bin/docker build -q --network host --force-rm --build-arg BASE_IMAGE="$BASE_IMAGE" \
    -t postgres:15 docker/postgres-standin >"$dir/standin.log" 2>&1 || { tail -20 "$dir/standin.log" >&2; exit 1; }
  log "postgres:15 stand-in from Debian's postgresql-15 in $((SECONDS - t)) s"
}
if [[ $cmd == standin ]]; then
  standin
  exit
fi
[[ $cmd == up || $cmd == daemon ]] || { echo "$usage" >&2; exit 2; }
[[ ! -e $dir ]] || { echo "provision: $dir exists" >&2; exit 2; }
[[ $(id -u) -eq 0 ]] || { echo "provision: run as root (apt-get, dockerd)" >&2; exit 1; }
for old in /tmp/otoc-docker.*; do
  [[ -d $old ]] || continue
  pid=$(cat "$old/dockerd.pid" 2>/dev/null || true)
  [[ -n $pid && $(cat "/proc/$pid/comm" 2>/dev/null) == dockerd ]] && continue
  log "reclaiming what a killed run left: $old"
  teardown "$old" || true
done
for p in $(stale_veths); do log "deleting $p: on docker0 with no dockerd"; ip link delete "$p" || true; done
mkdir -p "$dir"

# ------------------------------------------------------------------------- packages
apt_install() {
  log "installing $*"
  local apt=(apt-get -qq -o DPkg::Lock::Timeout=600)
  DEBIAN_FRONTEND=noninteractive "${apt[@]}" install -y --no-install-recommends "$@" >>"$dir/apt.log" 2>&1 \
    || { "${apt[@]}" update >>"$dir/apt.log" 2>&1 \
         && DEBIAN_FRONTEND=noninteractive "${apt[@]}" install -y --no-install-recommends "$@" >>"$dir/apt.log" 2>&1; } \
    || { tail -20 "$dir/apt.log" >&2; return 1; }
}
# Debian's client matches Debian's daemon; another docker on PATH may be newer and lack the
# legacy builder the checks use (DOCKER_BUILDKIT=0: no buildx, nothing to pull).
need=()
for c in dockerd:docker.io /usr/bin/docker:docker.io iptables:iptables curl:curl git:git jq:jq; do
  command -v "${c%%:*}" >/dev/null || need+=("${c#*:}")
done
/usr/bin/docker compose version >/dev/null 2>&1 || command -v docker-compose >/dev/null || need+=(docker-compose)
[[ -n ${OTOC_DOCKER_DATA_ROOT:-} ]] || command -v debootstrap >/dev/null || need+=(debootstrap)
((${#need[@]} == 0)) || apt_install $(printf '%s\n' "${need[@]}" | sort -u)
mkdir -p "$dir/bin"
ln -s /usr/bin/docker "$dir/bin/docker"
if /usr/bin/docker compose version >/dev/null 2>&1; then compose="docker compose"; else compose=docker-compose; fi

# What this machine's apt sees, for the containers: its Debian mirror and suites, the apt
# settings that reach them (proxy, validity checks), and the packages it has downloaded as
# hard links (debootstrap and apt take one from there only when its checksum is the one
# the index names, so the packages installed are the same; only their way here is shorter).
apt-get indextargets --no-release-info --format '$(SITE) $(RELEASE) $(COMPONENT)' 'Created-By: Packages' \
  | awk '$2 ~ /^bookworm(-updates|-security)?$/ {print "deb", $1, $2, $3}' | sort -u >"$dir/sources.list"
grep -q ' bookworm ' "$dir/sources.list" || { echo "provision: no bookworm entry in this machine's apt sources" >&2; exit 1; }
mkdir -p "$dir/apt.conf.d"
for f in /etc/apt/apt.conf /etc/apt/apt.conf.d/*; do
  [[ -f $f ]] && grep -qE 'Proxy|Check-Valid-Until|Check-Date' "$f" && cp "$f" "$dir/apt.conf.d/90host-${f##*/}"
done
if [[ ${OTOC_DOCKER_APT_CACHE:-1} == 1 ]] && mkdir -p "$dir/apt-cache/partial" \
   && find /var/cache/apt/archives -maxdepth 1 -name '*.deb' -print0 | xargs -0 -r cp -l -t "$dir/apt-cache/"; then
  chmod 0777 "$dir/apt-cache/partial"  # apt downloads as _apt
else
  rm -rf "$dir/apt-cache"
fi

# --------------------------------------------------------------------------- dockerd
export DOCKER_HOST=${DOCKER_HOST:-}
if [[ -n $DOCKER_HOST ]] || timeout 20 /usr/bin/docker info >/dev/null 2>&1; then
  timeout 20 /usr/bin/docker info >/dev/null || { echo "provision: no Docker daemon at $DOCKER_HOST" >&2; exit 1; }
  log "using the Docker daemon that answers at ${DOCKER_HOST:-the default socket}"
  [[ -n $DOCKER_HOST ]] || DOCKER_HOST=unix:///var/run/docker.sock
else
  DOCKER_HOST=unix://$dir/docker.sock
  # A bridge of this run's own, not docker0: two daemons on one bridge would hand out the
  # same addresses (another helper's CI, a kept daemon), and a published port would reach
  # the other's container. Its /24 is one no route on this machine covers yet.
  bridge=otoc-${dir##*.}
  for i in $(seq 0 255); do
    subnet=10.213.$(((RANDOM + i) % 256))
    ip route | grep -q "^$subnet\." || break
  done
  ip link add "$bridge" type bridge && ip addr add "$subnet.1/24" dev "$bridge" && ip link set "$bridge" up \
    || { echo "provision: cannot make the bridge $bridge" >&2; exit 1; }
  echo "$bridge" >"$dir/bridge"
  echo "$subnet.0/24" >"$dir/subnet"
  # Docker's own iptables chains stay out of the host's firewall: one masquerade rule of
  # this run's (way_out, undone by `down`) lets its bridge out, so that
  # `docker build` and `docker run` work as printed; published loopback ports go through
  # docker-proxy. overlay2 first, vfs where the kernel refuses it.
  for driver in overlay2 vfs; do
    log "starting dockerd ($driver; log $dir/dockerd.log)"
    dockerd --data-root "${OTOC_DOCKER_DATA_ROOT:-$dir/root}" --exec-root "$dir/exec" \
      --pidfile "$dir/dockerd.pid" --host "$DOCKER_HOST" --storage-driver "$driver" \
      --bridge "$bridge" --iptables=false --ip-masq=false --ip-forward=false --userland-proxy=true \
      >>"$dir/dockerd.log" 2>&1 </dev/null &
    pid=$!
    for _ in $(seq 1 100); do
      /usr/bin/docker info >/dev/null 2>&1 && break
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.3
    done
    /usr/bin/docker info >/dev/null 2>&1 && break
    tail -5 "$dir/dockerd.log" >&2
    stop_pid "$pid" 10
    pid=
  done
  [[ -n $pid ]] || { echo "provision: dockerd did not start" >&2; exit 1; }
  way_out add "$dir" || { echo "provision: no route out of the default bridge (iptables)" >&2; exit 1; }
fi
cat >"$dir/env" <<EOF
export DOCKER_HOST=$DOCKER_HOST DOCKER_BUILDKIT=0 PATH=$dir/bin:\$PATH
export OTOC_DOCKER_DIR=$dir OTOC_COMPOSE="$compose" BASE_IMAGE=$BASE_IMAGE
EOF
log "dockerd $(/usr/bin/docker version -f '{{.Server.Version}}'), $(/usr/bin/docker info -f '{{.Driver}}, cgroup v{{.CgroupVersion}}')"

# ------------------------------------------------------------------------ base image
if ! /usr/bin/docker image inspect "$BASE_IMAGE" >/dev/null 2>&1; then
  t=$SECONDS
  command -v debootstrap >/dev/null || apt_install debootstrap
  rootfs=$dir/rootfs
  mirror=$(awk '$3 == "bookworm" {print $2; exit}' "$dir/sources.list")
  eval "$(apt-config shell proxy Acquire::http::Proxy)"
  cache=()
  [[ -d $dir/apt-cache ]] && cache=(--cache-dir="$dir/apt-cache")
  log "debootstrap --variant=minbase bookworm $mirror (log $dir/debootstrap.log)"
  # In two stages, so that the second installs with the slim image's dpkg settings (no
  # fsync per unpacked file: a container's file system is thrown away on a crash anyway).
  http_proxy=${proxy:-${http_proxy:-}} timeout 900 debootstrap --foreign --variant=minbase "${cache[@]}" \
    bookworm "$rootfs" "$mirror" >"$dir/debootstrap.log" 2>&1 || { tail -20 "$dir/debootstrap.log" >&2; exit 1; }
  cp docker/slim/dpkg.cfg.d/* "$rootfs/etc/dpkg/dpkg.cfg.d/"
  timeout 900 chroot "$rootfs" /debootstrap/debootstrap --second-stage >>"$dir/debootstrap.log" 2>&1 \
    || { tail -20 "$dir/debootstrap.log" >&2; exit 1; }
  # Trimmed like Debian's official slim image, with its apt settings; apt reaches what
  # this machine's apt reaches.
  cp docker/slim/apt.conf.d/* "$rootfs/etc/apt/apt.conf.d/"
  cp "$dir/sources.list" "$rootfs/etc/apt/sources.list"
  cp "$dir"/apt.conf.d/* "$rootfs/etc/apt/apt.conf.d/" 2>/dev/null || true
  find "$rootfs/usr/share/doc" -mindepth 1 -not -name copyright -not -type d -delete
  rm -rf "$rootfs"/usr/share/{man,groff,info,lintian,linda,locale}/* "$rootfs"/var/cache/apt/archives/*.deb \
         "$rootfs"/var/cache/apt/*.bin "$rootfs"/var/lib/apt/lists/* "$rootfs"/var/log/* "$rootfs"/tmp/*
  : >"$rootfs/etc/machine-id"
  tar -C "$rootfs" --numeric-owner -c . | /usr/bin/docker import \
    --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
    --change 'CMD ["bash"]' - "$BASE_IMAGE" >/dev/null
  rm -rf "$rootfs"
  log "base image $BASE_IMAGE by debootstrap in $((SECONDS - t)) s"
fi

[[ $cmd == daemon ]] || standin
log "ready: source $dir/env"
