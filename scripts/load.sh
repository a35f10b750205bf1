#!/usr/bin/env bash
# Load test of otoc-server on loopback (a benchmark, not a CI test):
#   1. GET /api/v1/jobs/{id} with keep-alive while a worker is solving;
#   2. a burst of BURST POST /api/v1/jobs into a queue sized to hold them, then kill -9
#      and a restart on the same data, counting how many were durably stored.
# Prints one table. Needs wrk and jq (apt-get install wrk jq).
# Usage: scripts/load.sh [path/to/otoc-server]   (default build/bin/otoc-server)
# Environment: DURATION (s, default 10), CONNECTIONS (default 32), THREADS (wrk, default 2),
#              BURST (default 5000), DATABASE_URL (postgresql://..., an empty database:
#              the store in PostgreSQL instead of SQLite in a temporary directory).
server=${1:-build/bin/otoc-server}
[[ $server == /* ]] || server=$PWD/$server
. "$(dirname "$0")/bench.sh"
need_server
duration=${DURATION:-10} connections=${CONNECTIONS:-32} threads=${THREADS:-2} burst=${BURST:-5000}
for c in wrk jq; do command -v $c >/dev/null || { echo "load: $c is not installed (apt-get install $c)" >&2; exit 1; }; done

# One worker, the request log at info level to a file, a queue that holds the burst.
flags=(--workers 1 --queue-size $((burst * 2)) --retention-count 0 --shutdown-grace 1
       --http-threads $((connections + 16)) ${DATABASE_URL:+--database-url "$DATABASE_URL"})
start_server load "${flags[@]}"
status() { curl -sf "$api/jobs/$1" | jq -r "$2"; }
submitted() { curl -sf "$api/metrics" | sed -n 's/^otoc_jobs_submitted_total //p'; }

# A solve that keeps the one worker busy for the whole run, long by construction (and
# within --max-work): alpha = 1e-300 makes each iteration's line search run to its end.
long='{"preset":"fig2a","overrides":{"horizon":3000,"solver":{"iterations":30000,"dt":0.01,"alpha":1e-300}}}'
job=$(curl -sf -H 'Content-Type: application/json' -d "$long" "$api/jobs" | jq -r .id)
for _ in $(seq 100); do [[ $(status "$job" .status) == running ]] && break; sleep 0.05; done
echo "solving: job $job is $(status "$job" .status)" >&2
wrk -t"$threads" -c"$connections" -d"${duration}s" --latency "$api/jobs/$job" >"$work/get.txt"
get_rps=$(sed -n 's/^Requests\/sec: *//p' "$work/get.txt")
get_p99=$(awk '$1 == "99%" {print $2}' "$work/get.txt")
iteration=$(status "$job" '.progress.iterate.k // "none yet"')

# The burst, timed here from launch until the server counts every submission (wrk runs
# for its whole -d even after every thread stopped).
before=$(submitted)
t0=$(date +%s.%N)
PER_THREAD=$(((burst + threads - 1) / threads)) wrk -t"$threads" -c"$connections" -d60s \
  -s scripts/load_post.lua "$api/jobs" >"$work/post.txt" 2>"$work/post.err" &
wrk_pid=$!
while (($(submitted) - before < burst)) && kill -0 "$wrk_pid" 2>/dev/null; do sleep 0.01; done
t1=$(date +%s.%N)
kill -INT "$wrk_pid" 2>/dev/null || true
wait "$wrk_pid" 2>/dev/null || true
accepted=$(($(submitted) - before))
others=$(grep -c '^status' "$work/post.err" || true)
post_s=$(awk -v a="$t0" -v b="$t1" 'BEGIN {printf "%.2f", b - a}')

# Durability: kill -9 now, restart on the same data, count what is stored.
kill -KILL "$pid"
wait "$pid" 2>/dev/null || true
start_server load "${flags[@]}"
stored=0 cursor=
while :; do
  curl -sf "$api/jobs?limit=1000${cursor:+&cursor=$cursor}" >"$work/page.json"
  stored=$((stored + $(jq '.jobs | length' "$work/page.json")))
  cursor=$(jq -r '.next_cursor // empty' "$work/page.json")
  [[ -n $cursor ]] || break
done

row "GET /api/v1/jobs/{id} while solving ($threads threads, $connections connections, ${duration} s)" "$get_rps req/s, p99 $get_p99"
row "the solve meanwhile" "advanced to iteration $iteration"
row "burst of $burst POST /api/v1/jobs" "$accepted accepted (202) in $post_s s = $(awk -v n="$accepted" -v s="$post_s" 'BEGIN {printf "%.0f", n / s}')/s; other answers: $others"
row "after kill -9 and a restart" "$stored of $((accepted + 1)) jobs stored (the burst and the long solve)"
print_table "scripts/load.sh, the store on $([[ -n ${DATABASE_URL:-} ]] && echo PostgreSQL || echo SQLite)" figure value
