# Sourced by the benchmarks (load.sh, hostile_load.sh, sweep_bench.sh, cluster_bench.sh):
# one way to start otoc-server and a PostgreSQL of their own, one table of figures each.
#   server=PATH; need_server      the otoc-server binary, checked
#   start_server NAME FLAGS...    otoc-server on a free loopback port, its data directory
#                                 $work/NAME (a second start of NAME reopens it), stdout in
#                                 $work/NAME.out, its log in $work/NAME.log; sets pid, port
#                                 and api (http://127.0.0.1:PORT/api/v1); SIGTERM at exit
#   start_postgres                a PostgreSQL cluster in $work/pg; sets pg_url
#   row CELL...                   appends one row to the table
#   print_table TITLE HEADER...   prints it: the title with the commit, the date, the
#                                 machine and the load average, then the rows (Markdown)
# Figures are the benchmark's; the load average is printed so that a loaded machine shows.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
work=$(mktemp -d /tmp/otoc-bench.XXXXXX)
chmod 755 "$work"  # as root the PostgreSQL cluster below it belongs to the postgres user
mkdir -p "$work/static"
pids=()
bench_cleanup() {
  local p
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  if [[ -d $work/pg ]]; then tests/support/pg_cluster.sh stop "$work/pg" >/dev/null 2>&1 || true; fi
  rm -rf "$work"
}
trap bench_cleanup EXIT
python=/usr/bin/python3

need_server() {
  [[ -x $server ]] || { echo "${0##*/}: $server not found; build first (make build)" >&2; exit 1; }
}
start_server() {
  local name=$1
  shift
  "$server" --host 127.0.0.1 --port 0 --data-dir "$work/$name" --static-dir "$work/static" "$@" \
    >"$work/$name.out" 2>>"$work/$name.log" &
  pid=$!
  pids+=("$pid")
  for _ in $(seq 1 400); do
    grep -q listening "$work/$name.out" 2>/dev/null && break
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.05
  done
  port=$(sed -n 's|^otoc-server listening on http://127.0.0.1:\([0-9]*\).*|\1|p' "$work/$name.out")
  [[ -n $port ]] || { echo "${0##*/}: server $name did not start:" >&2; cat "$work/$name.log" >&2; exit 1; }
  api=http://127.0.0.1:$port/api/v1
}
start_postgres() {
  pg_url=$(tests/support/pg_cluster.sh start "$work/pg" | tail -1)
}

rows=()
row() {
  local IFS=$'\t'
  rows+=("$*")
}
print_table() {
  local title=$1 header="|" rule="|" h line
  shift
  for h in "$@"; do header+=" $h |" rule+=" --- |"; done
  echo
  echo "$title: $(git rev-parse --short HEAD 2>/dev/null || echo '?'), $(date -u +%F)," \
    "$(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
  echo
  echo "$header"
  echo "$rule"
  for line in "${rows[@]}"; do echo "| ${line//$'\t'/ | } |"; done
}
