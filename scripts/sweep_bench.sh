#!/usr/bin/env bash
# Sweep benchmark, loopback only, bounded (each step has a timeout). Measures, in one run:
#  - a 1,000-point fig4a-class sweep (fig4a, 2 iterations, horizon 20): throughput against
#    workers x the single-solve rate, the service's overhead and CPU per point beside the
#    CLI's for the same points, the stored bytes per point (sweep_bench.py);
#  - a 100,000-point sweep: the time to validate, store and accept it (the 202), and the
#    server's peak RSS.
# Prints one table. Needs jq.
# Usage: scripts/sweep_bench.sh [BUILD_DIR] [WORKERS]   (default build, 2)
# With OTOC_DATABASE_URL set (postgresql://..., an empty database) the server stores on
# PostgreSQL instead of SQLite (the one node of a cluster).
build=${1:-build}
[[ $build == /* ]] || build=$PWD/$build
workers=${2:-2}
server=$build/bin/otoc-server
. "$(dirname "$0")/bench.sh"
need_server
start_server sweep --workers "$workers" --log-level warn ${OTOC_DATABASE_URL:+--database-url "$OTOC_DATABASE_URL"}
post() { curl -sS --max-time 60 -X POST "$api/sweeps" -H 'Content-Type: application/json' -d @"$1"; }
cpu() { awk -v hz="$(getconf CLK_TCK)" '{printf "%.3f", ($14 + $15) / hz}' "/proc/$pid/stat"; }

echo '{"base": {"preset": "fig4a", "overrides": {"horizon": 20, "solver": {"iterations": 2}}},
 "axes": [{"path": "/objective/C2", "logspace": [0.001, 1, 40]},
          {"path": "/game/theta", "linspace": [0.3, 0.9, 25]}]}' >"$work/s1k.json"
c0=$(cpu)
t0=$(date +%s.%N)
id=$(post "$work/s1k.json" | jq -r .id)
# The sweep's event stream until its `done` event: the client's submit-to-done, no polling.
curl -sSN --max-time 600 "$api/sweeps/$id/events" | grep -m1 -q '^event: done'
t1=$(date +%s.%N)
c1=$(cpu)
curl -sS --max-time 30 "$api/sweeps/$id/points?columns=solve_ms" >"$work/table.json"
curl -sS --max-time 10 "$api/sweeps/$id" >"$work/status.json"
# The same points solved by the CLI on one thread: the CPU the solves themselves take.
# Server CPU less this is the service's own per point, a figure load hardly moves.
/usr/bin/time -f '%U %S' -o "$work/cli_cpu" "$build/bin/otoc" sweep "$work/s1k.json" --threads 1 >/dev/null
db=()
[[ -z ${OTOC_DATABASE_URL:-} ]] && db=(--db "$work/sweep/otoc.db")
while IFS= read -r line; do rows+=("$line"); done < <("$python" scripts/sweep_bench.py \
  --table "$work/table.json" --status "$work/status.json" --workers "$workers" \
  --wall "$(awk -v a="$t0" -v b="$t1" 'BEGIN {print b - a}')" \
  --server-cpu "$(awk -v a="$c0" -v b="$c1" 'BEGIN {print b - a}')" \
  --cli-cpu "$(awk '{print $1 + $2}' "$work/cli_cpu")" "${db[@]}")
[[ -n ${db[*]} ]] && row "store files after the 1k sweep" "$(du -cb "$work/sweep"/otoc.db* | tail -1 | cut -f1) bytes"

echo '{"base": {"preset": "fig4a", "overrides": {"solver": {"iterations": 1}}},
 "axes": [{"path": "/objective/C2", "logspace": [0.001, 1, 400]},
          {"path": "/game/theta", "linspace": [0.3, 0.9, 250]}]}' >"$work/s100k.json"
t0=$(date +%s.%N)
code=$(curl -sS --max-time 60 -o "$work/accept.json" -w '%{http_code}' -X POST "$api/sweeps" \
  -H 'Content-Type: application/json' -d @"$work/s100k.json")
t1=$(date +%s.%N)
row "100,000-point sweep accepted" "HTTP $code in $(awk -v a="$t0" -v b="$t1" 'BEGIN {printf "%.2f", b - a}') s, $(jq -r .points "$work/accept.json") points"
curl -sS --max-time 10 -o /dev/null -X DELETE "$api/sweeps/$(jq -r .id "$work/accept.json")"
row "server RSS: peak, now" "$(awk '/^VmHWM|^VmRSS/ {printf "%s%d MB", n++ ? ", " : "", $2 / 1024}' "/proc/$pid/status")"
print_table "scripts/sweep_bench.sh, $workers workers" figure value
