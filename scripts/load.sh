#!/usr/bin/env bash
# Load test of otoc-server on loopback (issue 3's benchmark; not a CI test).
#   1. GET /api/v1/jobs/{id} with keep-alive while a worker is solving.
#   2. A burst of 5,000 POST /api/v1/jobs into a queue sized to hold them,
#      then kill -9 and a restart to count how many were durably stored.
# Usage: scripts/load.sh [path/to/otoc-server]   (default build/bin/otoc-server)
# Environment: DURATION (s, default 10), CONNECTIONS (default 32), THREADS (wrk, default 2),
#              BURST (default 5000), DATABASE_URL (postgresql://..., an empty database:
#              the store in PostgreSQL instead of SQLite in a temporary directory).
set -euo pipefail
cd "$(dirname "$0")/.."

server=${1:-build/bin/otoc-server}
duration=${DURATION:-10}
connections=${CONNECTIONS:-32}
threads=${THREADS:-2}
burst=${BURST:-5000}
[[ -x $server ]] || { echo "load: $server not found; build first (make build)" >&2; exit 1; }
command -v wrk >/dev/null || { echo "load: wrk is not installed (apt-get install wrk)" >&2; exit 1; }

work=$(mktemp -d)
pid=""
cleanup() {
  if [[ -n $pid ]] && kill -0 "$pid" 2>/dev/null; then kill -TERM "$pid"; wait "$pid" || true; fi
  rm -rf "$work"
}
trap cleanup EXIT

start_server() {  # prints nothing; sets pid and base
  "$server" --host 127.0.0.1 --port 0 --data-dir "$work/data" --static-dir "$work" \
    ${DATABASE_URL:+--database-url "$DATABASE_URL"} \
    --workers 1 --queue-size $((burst * 2)) --retention-count 0 --shutdown-grace 1 \
    --http-threads $((connections + 16)) >"$work/stdout" 2>>"$work/server.log" &
  pid=$!
  for _ in $(seq 100); do
    grep -q listening "$work/stdout" 2>/dev/null && break
    sleep 0.05
  done
  port=$(sed -n 's|.*http://127.0.0.1:\([0-9]*\).*|\1|p' "$work/stdout")
  [[ -n $port ]] || { echo "load: server did not start; log:" >&2; cat "$work/server.log" >&2; exit 1; }
  base="http://127.0.0.1:$port/api/v1"
}

json_field() { python3 -c "import json,sys; print(json.load(sys.stdin)$1)"; }

start_server
echo "server: $server on port $port (1 worker; request log at info level to a file)"

# A solve that keeps the one worker busy for the whole run.
# Long by construction (and within --max-work): alpha = 1e-300 makes each
# iteration's line search run to its end.
long='{"preset":"fig2a","overrides":{"horizon":3000,"solver":{"iterations":30000,"dt":0.01,"alpha":1e-300}}}'
job=$(curl -sf -H 'Content-Type: application/json' -d "$long" "$base/jobs" | json_field '["id"]')
for _ in $(seq 100); do
  [[ $(curl -sf "$base/jobs/$job" | json_field '["status"]') == running ]] && break
  sleep 0.05
done
echo "solving: job $job is $(curl -sf "$base/jobs/$job" | json_field '["status"]')"

echo
echo "== GET /api/v1/jobs/{id}: $threads threads, $connections connections, ${duration}s =="
wrk -t"$threads" -c"$connections" -d"${duration}s" --latency "$base/jobs/$job" | tee "$work/get.txt"
iteration=$(curl -sf "$base/jobs/$job" | json_field '["progress"]["iterate"]["k"]')
echo "the solve advanced to iteration $iteration meanwhile"

# The burst: each wrk thread stops after its share of POSTs.
per_thread=$(((burst + threads - 1) / threads))
cat >"$work/post.lua" <<LUA
wrk.method = "POST"
wrk.headers["Content-Type"] = "application/json"
wrk.body = '{"preset":"fig4a","overrides":{"solver":{"iterations":1}}}'
local sent, done = 0, 0
request = function()
  sent = sent + 1
  return wrk.format()
end
response = function(status, headers, body)
  done = done + 1
  if status ~= 202 then io.stderr:write("status " .. status .. "\n") end
  if done >= $per_thread then wrk.thread:stop() end
end
LUA
echo
echo "== burst of $burst POST /api/v1/jobs: $threads threads, $connections connections =="
# wrk runs for its whole -d even after every thread stopped, so the burst is
# timed here: from launch until the server counts every submission.
before=$(curl -sf "$base/metrics" | sed -n 's/^otoc_jobs_submitted_total //p')
t0=$(date +%s.%N)
wrk -t"$threads" -c"$connections" -d60s -s "$work/post.lua" "$base/jobs" >"$work/post.txt" 2>"$work/post.err" &
wrk_pid=$!
while :; do
  now=$(curl -sf "$base/metrics" | sed -n 's/^otoc_jobs_submitted_total //p')
  ((now - before >= burst)) && break
  kill -0 "$wrk_pid" 2>/dev/null || break
  sleep 0.01
done
t1=$(date +%s.%N)
kill -INT "$wrk_pid" 2>/dev/null || true
wait "$wrk_pid" 2>/dev/null || true
accepted=$(( $(curl -sf "$base/metrics" | sed -n 's/^otoc_jobs_submitted_total //p') - before ))
others=$(grep -c '^status' "$work/post.err" || true)
post_rps=$(python3 -c "print(round($accepted / ($t1 - $t0)))")
sed -n '/Latency/p' "$work/post.txt"
echo "accepted (202): $accepted in $(python3 -c "print(round($t1 - $t0, 2))") s = $post_rps/s; other answers: $others"

# Durability: kill -9 now, restart on the same data dir, count what is stored.
kill -KILL "$pid"
wait "$pid" 2>/dev/null || true
pid=""
start_server
stored=0
cursor=""
while :; do
  page=$(curl -sf "$base/jobs?limit=1000${cursor:+&cursor=$cursor}")
  n=$(echo "$page" | json_field '["jobs"].__len__()')
  stored=$((stored + n))
  cursor=$(echo "$page" | json_field '["next_cursor"] or ""')
  [[ -z $cursor ]] && break
done
echo "after kill -9 and restart: $stored jobs in the store (expected $((accepted + 1)): the burst plus the long solve)"

get_rps=$(sed -n 's/^Requests\/sec: *//p' "$work/get.txt")
echo
echo "summary: GET ${get_rps} req/s while solving; POST ${post_rps}/s accepted and durable; stored ${stored}/$((accepted + 1))"
