#!/usr/bin/env bash
# A throwaway PostgreSQL 15 cluster for the tests, owned by the test run.
#   pg_cluster.sh start DIR   initdb into DIR (if new), start on a free loopback
#                             port with its socket in DIR; writes DIR/url
#                             (postgresql://...) and prints it
#                             (the port of an earlier start if still free)
#   pg_cluster.sh stop DIR    stops it by the PID in DIR/data/postmaster.pid
#   pg_cluster.sh restart DIR pg_ctl restart on the same port (durability tests)
# PostgreSQL refuses to run as root, so as root the cluster belongs to the
# `postgres` system user that Debian's package creates. Nothing is left
# running: `stop` (a CTest fixture cleanup) ends it, and a cluster whose
# owner process died is started afresh.
set -euo pipefail
cmd=${1:?usage: pg_cluster.sh start|stop|restart DIR}
dir=${2:?usage: pg_cluster.sh start|stop|restart DIR}
bin=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1)
[[ -x "$bin/initdb" ]] || { echo "pg_cluster: PostgreSQL server binaries not found (apt-get install postgresql)" >&2; exit 1; }

as_owner=()
if [[ $(id -u) -eq 0 ]]; then as_owner=(runuser -u postgres --); fi

free_port() {  # a loopback port nothing listens on
  local p
  for _ in $(seq 1 50); do
    p=$((20000 + RANDOM % 20000))
    if ! (exec 3<>/dev/tcp/127.0.0.1/$p) 2>/dev/null; then echo "$p"; return; fi
  done
  echo "pg_cluster: no free port found" >&2; return 1
}

case $cmd in
  start)
    mkdir -p "$dir"
    dir=$(cd "$dir" && pwd)
    if [[ ! -f "$dir/data/PG_VERSION" ]]; then
      rm -rf "$dir/data"
      mkdir -p "$dir/data"
      [[ ${#as_owner[@]} -eq 0 ]] || chown postgres:postgres "$dir" "$dir/data"
      "${as_owner[@]}" "$bin/initdb" -D "$dir/data" -U otoc --auth=trust -E UTF8 --no-locale \
        >"$dir/initdb.log" 2>&1 || { cat "$dir/initdb.log" >&2; exit 1; }
    fi
    [[ ${#as_owner[@]} -eq 0 ]] || chown postgres:postgres "$dir"
    # One left running by a run that died: stop it, this run owns the cluster.
    if "${as_owner[@]}" "$bin/pg_ctl" -D "$dir/data" status >/dev/null 2>&1; then
      "${as_owner[@]}" "$bin/pg_ctl" -D "$dir/data" -w -t 30 -m fast stop >/dev/null
    fi
    # Started again after a stop: the same port, so that its URL still holds.
    port=$(cat "$dir/port" 2>/dev/null || true)
    if [[ -z "$port" ]] || (exec 3<>/dev/tcp/127.0.0.1/$port) 2>/dev/null; then port=$(free_port); fi
    # Small and fast: a test cluster needs no durability across machine crashes,
    # but fsync stays on so that the tests exercise what real deployments do.
    # A port free when picked may be taken before the postmaster binds it (tests
    # beside this one start servers on random ports): then another port.
    for attempt in 1 2 3 4 5; do
      echo "$port" >"$dir/port"
      seen=0
      [[ ! -f "$dir/server.log" ]] || seen=$(wc -l <"$dir/server.log")
      "${as_owner[@]}" "$bin/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -t 30 \
        -o "-p $port -k $dir -c listen_addresses=127.0.0.1 -c max_connections=200 -c shared_buffers=64MB" \
        start >/dev/null && break
      if [[ $attempt -lt 5 ]] && tail -n +"$((seen + 1))" "$dir/server.log" | grep -q "Address already in use"; then
        port=$(free_port)
        continue
      fi
      tail -20 "$dir/server.log" >&2; exit 1
    done
    "${as_owner[@]}" "$bin/createdb" -h 127.0.0.1 -p "$port" -U otoc otoc 2>/dev/null || true
    echo "postgresql://otoc@127.0.0.1:$port/otoc" | tee "$dir/url"
    ;;
  restart)
    port=$(cat "$dir/port")
    "${as_owner[@]}" "$bin/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -t 30 -m fast \
      -o "-p $port -k $dir -c listen_addresses=127.0.0.1 -c max_connections=200 -c shared_buffers=64MB" \
      restart >/dev/null
    ;;
  stop)
    if [[ -f "$dir/data/postmaster.pid" ]]; then
      "${as_owner[@]}" "$bin/pg_ctl" -D "$dir/data" -w -t 30 -m fast stop >/dev/null 2>&1 || {
        pid=$(head -1 "$dir/data/postmaster.pid")
        kill -TERM "$pid" 2>/dev/null || true
      }
    fi
    ;;
  *) echo "usage: pg_cluster.sh start|stop|restart DIR" >&2; exit 2 ;;
esac
