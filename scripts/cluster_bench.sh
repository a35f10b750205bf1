#!/usr/bin/env bash
# Many nodes on one PostgreSQL database (issue 11), measured in one run:
#  1. claim latency: a submission's commit to a worker starting it, with idle
#     workers (LISTEN/NOTIFY wake-ups), median and p99 over N_CLAIM jobs;
#  2. scale-out: N_JOBS fig4a jobs on one node with one worker, then on two
#     worker nodes with one worker each; the wall time of each and the ratio.
# Starts its own PostgreSQL (tests/support/pg_cluster.sh) in a temporary
# directory and stops it at the end. Not a CTest test: figures depend on the
# machine and its load (printed). Usage:
#   scripts/cluster_bench.sh [build/bin/otoc-server]
# Also the CPU that PostgreSQL and the nodes use per job in the two-node
# phase, and its transactions per job (pg_stat_database), which a loaded
# machine distorts far less than wall times.
# Environment: N_CLAIM (200; 0 skips the claim latency), N_JOBS (200), RUNS (1:
# the scale-out pair repeated, each on fresh databases, the median ratio
# printed), PERF_DATA (a path: `perf record -a -g` into it during the
# two-node phase of the last run).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-build/bin/otoc-server}
n_claim=${N_CLAIM:-200}
n_jobs=${N_JOBS:-200}
runs=${RUNS:-1}
[[ -x "$bin" ]] || { echo "cluster_bench: $bin not found (build otoc-server)" >&2; exit 1; }

work=$(mktemp -d /tmp/otoc-cluster-bench.XXXXXX)
chmod 755 "$work"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  tests/support/pg_cluster.sh stop "$work/pg" >/dev/null 2>&1 || true
  rm -rf "$work"
}
trap cleanup EXIT

admin=$(tests/support/pg_cluster.sh start "$work/pg" | tail -1)
mkdir -p "$work/static"
db() { psql -qAtX "${admin%/*}/$1" -c "$2"; }

# start_node DB NAME ARGS...: runs otoc-server; its port in $port
start_node() {
  local dbname=$1 name=$2
  shift 2
  "$bin" --port 0 --database-url "${admin%/*}/$dbname" --node-id "$name" \
    --static-dir "$work/static" --data-dir "$work/$name" --log-level warn \
    --retention-count 0 "$@" >"$work/$name.out" 2>"$work/$name.log" &
  pids+=($!)
  for _ in $(seq 1 100); do
    if grep -q "listening on" "$work/$name.out" 2>/dev/null; then
      port=$(sed -n 's/.*127.0.0.1:\([0-9]*\).*/\1/p' "$work/$name.out")
      return
    fi
    sleep 0.1
  done
  echo "cluster_bench: node $name did not start" >&2
  cat "$work/$name.log" >&2
  exit 1
}

# CPU seconds used so far by PostgreSQL (the postmaster, its children that
# have exited, reaped into its cutime and cstime, and those alive) or, with
# PIDs, by those processes: figures a loaded machine does not distort much.
pg_cpu() {
  python3 - "$(head -1 "$work/pg/data/postmaster.pid")" <<'EOF'
import os, sys
pm, hz = sys.argv[1], os.sysconf("SC_CLK_TCK")
def stat(pid):  # the fields after the command's name: [0] state, [1] ppid, [11] utime ...
    with open(f"/proc/{pid}/stat") as f:
        return f.read().rsplit(")", 1)[1].split()
t = sum(int(x) for x in stat(pm)[11:15])
for pid in filter(str.isdigit, os.listdir("/proc")):
    try:
        s = stat(pid)
    except OSError:
        continue
    if s[1] == pm:
        t += int(s[11]) + int(s[12])
print(t / hz)
EOF
}
proc_cpu() {
  python3 - "$@" <<'EOF'
import os, sys
hz = os.sysconf("SC_CLK_TCK")
t = 0
for pid in sys.argv[1:]:
    with open(f"/proc/{pid}/stat") as f:
        s = f.read().rsplit(")", 1)[1].split()
    t += int(s[11]) + int(s[12])
print(t / hz)
EOF
}

echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"

if ((n_claim > 0)); then
# 1. Claim latency. Jobs one at a time (each waits for the last to be
# claimed), so a worker is always idle and waiting on LISTEN. The commit
# time is the client's receipt of the 202 (the answer follows the commit):
# "start - 202" slightly understates commit -> start, by the answer's
# trip; "start - created" overstates it by the commit itself.
psql -qAtX "$admin" -c "CREATE DATABASE claim" >/dev/null
start_node claim c1 --workers 2
python3 - "$port" "$n_claim" "$work/claims.txt" <<'EOF'
import json, sys, time, urllib.request
port, n, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
body = json.dumps({"preset": "fig4a", "overrides": {"solver": {"iterations": 1}}}).encode()
with open(out, "w") as f:
    for i in range(n):
        req = urllib.request.Request(f"http://127.0.0.1:{port}/api/v1/jobs", data=body,
                                     headers={"Content-Type": "application/json"})
        with urllib.request.urlopen(req) as r:
            job = json.load(r)
        acked = time.time()
        f.write(f"{job['id']} {acked:.6f}\n")
        # wait until it has started (and finished: the workers are idle again)
        while True:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/v1/jobs/{job['id']}") as r:
                if json.load(r)["status"] in ("succeeded", "failed"):
                    break
            time.sleep(0.005)
        time.sleep(0.02)
EOF
{
  echo "CREATE TEMP TABLE acked (id text, t double precision);"
  awk '{printf "INSERT INTO acked VALUES (%s, %s);\n", "'"'"'" $1 "'"'"'", $2}' "$work/claims.txt"
  cat <<'SQL'
SELECT 'claim latency, start - 202 (ms): median ' ||
       round(percentile_cont(0.5) WITHIN GROUP (ORDER BY d)::numeric, 1) || ', p99 ' ||
       round(percentile_cont(0.99) WITHIN GROUP (ORDER BY d)::numeric, 1) || ', max ' ||
       round(max(d)::numeric, 1)
FROM (SELECT (extract(epoch FROM r.started_at) - a.t) * 1000 AS d
      FROM job_runs r JOIN acked a ON a.id = r.job_id) x;
SELECT 'claim latency, start - created (ms): median ' ||
       round(percentile_cont(0.5) WITHIN GROUP (ORDER BY d)::numeric, 1) || ', p99 ' ||
       round(percentile_cont(0.99) WITHIN GROUP (ORDER BY d)::numeric, 1)
FROM (SELECT extract(epoch FROM r.started_at) * 1000 - j.created_ms AS d
      FROM job_runs r JOIN jobs j ON j.id = r.job_id) x;
SQL
} | psql -qAtX "${admin%/*}/claim"
echo "load average after claims: $(cut -d' ' -f1-3 /proc/loadavg)"
fi

# 2. Scale-out: the same N_JOBS fig4a jobs (the preset as it is) on one node
# with one worker, then on two worker nodes with one worker each (the
# jobs submitted to the first). Wall time: first submission to last end.
run_jobs() {  # PORT DB -> seconds
  local port=$1 dbname=$2
  python3 - "$port" "$n_jobs" <<'EOF'
import json, sys, time, urllib.request
port, n = int(sys.argv[1]), int(sys.argv[2])
body = json.dumps({"preset": "fig4a"}).encode()
t0 = time.time()
ids = []
for i in range(n):
    req = urllib.request.Request(f"http://127.0.0.1:{port}/api/v1/jobs", data=body,
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req) as r:
        ids.append(json.load(r)["id"])
# Done when no job is queued or running: one short indexed read per 50 ms
# (listing every job each time cost the database more than the jobs did).
while True:
    url = f"http://127.0.0.1:{port}/api/v1/jobs?status=queued,running&limit=1"
    with urllib.request.urlopen(url) as r:
        if not json.load(r)["jobs"]:
            break
    time.sleep(0.05)
print(f"{time.time() - t0:.2f}")
EOF
}
# One worker a node means one: no express worker, which on PostgreSQL too is
# one more per node and would take every fig4a job (1e5 of work) beside it.
ratios=()
for run in $(seq 1 "$runs"); do
  psql -qAtX "$admin" -c "CREATE DATABASE one_$run" -c "CREATE DATABASE two_$run" >/dev/null
  start_node "one_$run" "s1_$run" --workers 1 --express-work 0
  one=$(run_jobs "$port" "one_$run")
  echo "run $run: one node, one worker: $n_jobs fig4a jobs in $one s (load $(cut -d' ' -f1 /proc/loadavg))"
  kill "${pids[-1]}"
  start_node "two_$run" "w1_$run" --workers 1 --express-work 0
  api=$port
  start_node "two_$run" "w2_$run" --workers 1 --express-work 0
  pg0=$(pg_cpu)
  nodes0=$(proc_cpu "${pids[-1]}" "${pids[-2]}")
  perf_pid=
  if [[ -n "${PERF_DATA:-}" && $run == "$runs" ]]; then
    perf record -a -g -o "$PERF_DATA" >/dev/null 2>&1 &
    perf_pid=$!
  fi
  two=$(run_jobs "$api" "two_$run")
  if [[ -n $perf_pid ]]; then kill -INT "$perf_pid"; wait "$perf_pid" || true; fi
  nodes1=$(proc_cpu "${pids[-1]}" "${pids[-2]}")
  kill "${pids[-1]}" "${pids[-2]}"
  wait "${pids[-1]}" "${pids[-2]}" 2>/dev/null || true  # their backends' statistics are flushed
  sleep 0.5
  pg1=$(pg_cpu)
  python3 -c "n = $n_jobs; pg = $pg1 - $pg0; nodes = $nodes1 - $nodes0
print(f'run $run: two-node phase CPU per job: PostgreSQL {pg / n * 1000:.1f} ms, the nodes {nodes / n * 1000:.1f} ms (PostgreSQL {100 * pg / (pg + nodes):.0f}% of both)')"
  ratio=$(python3 -c "print(f'{$two / $one:.2f}')")
  ratios+=("$ratio")
  echo "run $run: two nodes, one worker each: $n_jobs fig4a jobs in $two s (load $(cut -d' ' -f1 /proc/loadavg)); ratio $ratio"
  # Every transaction of the two-node phase (the client's polls included),
  # a NOTIFY being one: the database's work per job.
  sleep 1
  db "two_$run" "SELECT 'run $run: two-node phase, per job: ' || round(xact_commit::numeric / $n_jobs, 1) || ' commits, ' || round(tup_inserted::numeric / $n_jobs, 1) || ' rows inserted, ' || round(tup_updated::numeric / $n_jobs, 1) || ' updated' FROM pg_stat_database WHERE datname = current_database()"
  db "two_$run" "SELECT 'run $run: runs per node: ' || string_agg(node || ' ' || n, ', ') || '; not succeeded: ' || (SELECT count(*) FROM jobs WHERE status <> 'succeeded') FROM (SELECT node, count(*) n FROM job_runs GROUP BY node ORDER BY node) x"
done
echo "ratio two / one: ${ratios[*]}; median $(printf '%s\n' "${ratios[@]}" | sort -n | awk '{a[NR]=$1} END {print (NR % 2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}') (target <= 0.6)"
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
