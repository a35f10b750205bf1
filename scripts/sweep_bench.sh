#!/usr/bin/env bash
# Sweep benchmark, loopback only, bounded (each step has a timeout; the
# server it starts is stopped on exit). Measures, in one run:
#  - a 1,000-point fig4a-class sweep (fig4a, 2 iterations, horizon 20):
#    throughput vs workers x the single-solve rate (mean of the points' own
#    solve_ms), service overhead per point, stored bytes per point;
#  - a 100,000-point sweep: time to validate, store and accept (the 202),
#    and the server's peak RSS.
# Usage: scripts/sweep_bench.sh [BUILD_DIR] [WORKERS]
# With OTOC_DATABASE_URL set (postgresql://..., an empty database) the server
# stores on PostgreSQL instead of SQLite (the one node of a cluster).
set -euo pipefail
BUILD=${1:-build}
WORKERS=${2:-2}
BIN="$BUILD/bin/otoc-server"
DIR=$(mktemp -d)
PID=
cleanup() { [ -n "$PID" ] && kill "$PID" 2>/dev/null; wait 2>/dev/null; rm -rf "$DIR"; }
trap cleanup EXIT
mkdir -p "$DIR/static"
"$BIN" --port 0 --data-dir "$DIR/data" --static-dir "$DIR/static" --workers "$WORKERS" \
  --log-level warn > "$DIR/out" 2> "$DIR/err" &
PID=$!
for _ in $(seq 100); do grep -q listening "$DIR/out" 2>/dev/null && break; sleep 0.1; done
URL=$(sed -n 's/^otoc-server listening on //p' "$DIR/out")/api/v1
post() { curl -sS --max-time 60 -X POST "$URL/sweeps" -H 'Content-Type: application/json' -d @"$1"; }
status() { curl -sS --max-time 10 "$URL/sweeps/$1"; }
field() { python3 -c "import json,sys; d=json.load(sys.stdin); print($1)"; }

cat > "$DIR/s1k.json" <<'DOC'
{"base": {"preset": "fig4a", "overrides": {"horizon": 20, "solver": {"iterations": 2}}},
 "axes": [{"path": "/objective/C2", "logspace": [0.001, 1, 40]},
          {"path": "/game/theta", "linspace": [0.3, 0.9, 25]}]}
DOC
# CPU seconds (user + sys) the server has used so far.
cpu() { awk -v hz="$(getconf CLK_TCK)" '{printf "%.3f", ($14 + $15) / hz}' "/proc/$PID/stat"; }
c0=$(cpu)
t0=$(date +%s.%N)
ID=$(post "$DIR/s1k.json" | field 'd["id"]')
# Waits on the sweep's event stream for its `done` event: one process, no
# polling, so the wall time is the client's submit-to-done.
curl -sSN --max-time 600 "$URL/sweeps/$ID/events" | grep -m1 -q '^event: done'
t1=$(date +%s.%N)
c1=$(cpu)
curl -sS --max-time 30 "$URL/sweeps/$ID/points?columns=solve_ms" > "$DIR/table.json"
status "$ID" > "$DIR/status.json"
# The same points solved by the CLI on one thread: the CPU the solves
# themselves take. Server CPU less this is the service's own CPU per point,
# a figure the machine's load does not move (wall-clock ratios it does).
/usr/bin/time -f '%U %S' -o "$DIR/cli_cpu" "$BUILD/bin/otoc" sweep "$DIR/s1k.json" --threads 1 > /dev/null
python3 - "$c0" "$c1" "$DIR/cli_cpu" <<'PY'
import sys
server = float(sys.argv[2]) - float(sys.argv[1])
u, s = map(float, open(sys.argv[3]).read().split()[-2:])
cli = u + s
print(f"CPU for the 1,000 points: server {server:.2f} s, otoc sweep --threads 1 {cli:.2f} s;"
      f" service CPU per point {(server - cli):.2f} ms (load-independent overhead)")
PY
python3 - "$t0" "$t1" "$WORKERS" "$DIR/table.json" "$DIR/status.json" <<'PY'
import json, sys
from datetime import datetime
t0, t1, workers = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
ms = json.load(open(sys.argv[4]))["columns"]["solve_ms"]
st = json.load(open(sys.argv[5]))
n, wall = len(ms), t1 - t0
mean = sum(ms) / n / 1000
rate, ideal = n / wall, workers / mean
print(f"1k sweep: {n} points in {wall:.2f} s = {rate:.1f} points/s; "
      f"single solve {mean*1000:.2f} ms -> workers x rate = {ideal:.1f}/s; ratio {rate/ideal:.3f}")
print(f"service overhead per point: {(wall*workers/n - mean)*1000:.2f} ms "
      "(wall x workers / points - mean solve)")
# The sweep's own running time, first point started to last point stored:
# without the POST's validation of the 1,000 specs and the polling.
t = lambda k: datetime.fromisoformat(st[k].replace("Z", "+00:00")).timestamp()
run = t("finished_at") - t("started_at")
print(f"running (started_at to finished_at) {run:.2f} s: ratio {n / run / ideal:.3f},"
      f" overhead per point {(run*workers/n - mean)*1000:.2f} ms")
PY
[ -z "${OTOC_DATABASE_URL:-}" ] && python3 - "$DIR/data/otoc.db" "$ID" <<'PY'
import sqlite3, sys
db = sqlite3.connect(f"file:{sys.argv[1]}?mode=ro", uri=True)
n, text = db.execute("SELECT count(*), sum(length(row) + length(status) + length(sweep_id) + 8)"
                     " FROM sweep_points WHERE sweep_id = ?", (sys.argv[2],)).fetchone()
pages = db.execute("SELECT count(*) FROM dbstat WHERE name = 'sweep_points'").fetchone()[0] \
    if False else None
print(f"stored bytes per point: {text / n:.0f} (row text and key)")
PY
[ -z "${OTOC_DATABASE_URL:-}" ] && ls -l "$DIR/data" | awk '{s+=$5} END {print "store files after the 1k sweep: " s " bytes"}'

python3 - > "$DIR/s100k.json" <<'PY'
import json
print(json.dumps({"base": {"preset": "fig4a", "overrides": {"solver": {"iterations": 1}}},
                  "axes": [{"path": "/objective/C2", "logspace": [0.001, 1, 400]},
                           {"path": "/game/theta", "linspace": [0.3, 0.9, 250]}]}))
PY
t0=$(date +%s.%N)
code=$(curl -sS --max-time 60 -o "$DIR/accept.json" -w '%{http_code}' -X POST "$URL/sweeps" \
  -H 'Content-Type: application/json' -d @"$DIR/s100k.json")
t1=$(date +%s.%N)
ID=$(field 'd["id"]' < "$DIR/accept.json")
echo "100k sweep: HTTP $code, accepted in $(python3 -c "print(f'{$t1 - $t0:.2f}')") s," \
  "points $(field 'd["points"]' < "$DIR/accept.json")"
curl -sS --max-time 10 -o /dev/null -X DELETE "$URL/sweeps/$ID"
grep -E 'VmHWM|VmRSS' /proc/$PID/status | tr -s ' \t' ' ' | paste -sd';'
