#!/usr/bin/env bash
# Many nodes on one PostgreSQL database, measured in one run:
#  1. claim latency: a submission's commit to a worker starting it, with idle workers
#     (LISTEN/NOTIFY wake-ups), median and p99 over N_CLAIM jobs;
#  2. scale-out: N_JOBS fig4a jobs on one node with one worker, then on two worker nodes
#     with one worker each; the wall time of each and the ratio; in the two-node phase the
#     CPU of PostgreSQL and of the nodes per job (figures a loaded machine distorts far
#     less than wall times) and the database's transactions per job.
# Starts its own PostgreSQL (tests/support/pg_cluster.sh) and stops it at the end. Not a
# CTest test: the figures depend on the machine and its load. Prints one table.
# Usage: scripts/cluster_bench.sh [build/bin/otoc-server]
# Environment: N_CLAIM (200; 0 skips the claim latency), N_JOBS (200), RUNS (1: the
# scale-out pair repeated, each on fresh databases, the median ratio printed), PERF_DATA
# (a path: `perf record -a -g` into it during the two-node phase of the last run).
server=${1:-build/bin/otoc-server}
[[ $server == /* ]] || server=$PWD/$server
. "$(dirname "$0")/bench.sh"
need_server
n_claim=${N_CLAIM:-200} n_jobs=${N_JOBS:-200} runs=${RUNS:-1}
bench=("$python" scripts/cluster_bench.py)
start_postgres
sql() { psql -qAtX "${pg_url%/*}/$1" -c "$2"; }
node() {  # node DB NAME FLAGS...: one otoc-server on database DB
  local db=$1 name=$2
  shift 2
  start_server "$name" --database-url "${pg_url%/*}/$db" --node-id "$name" --log-level warn \
    --retention-count 0 "$@"
}
load() { cut -d' ' -f1 /proc/loadavg; }

if ((n_claim > 0)); then
  sql otoc "CREATE DATABASE claim" >/dev/null
  node claim c1 --workers 2
  "${bench[@]}" claims "$port" "$n_claim" "$work/claims.txt"
  sql claim "SELECT r.job_id, extract(epoch FROM r.started_at), j.created_ms
             FROM job_runs r JOIN jobs j ON j.id = r.job_id" >"$work/runs.txt"
  while IFS= read -r line; do rows+=("$line"); done < <("${bench[@]}" latency "$work/claims.txt" "$work/runs.txt")
fi

# One worker a node means one: no express worker, which on PostgreSQL too is one more per
# node and would take every fig4a job beside it. Wall time: first submission to last end.
ratios=()
for run in $(seq 1 "$runs"); do
  sql otoc "CREATE DATABASE one_$run" >/dev/null
  sql otoc "CREATE DATABASE two_$run" >/dev/null
  node "one_$run" "s1_$run" --workers 1 --express-work 0
  one=$("${bench[@]}" run-jobs "$port" "$n_jobs")
  kill "$pid"
  node "two_$run" "w1_$run" --workers 1 --express-work 0
  first=$port nodes=("$pid")
  node "two_$run" "w2_$run" --workers 1 --express-work 0
  nodes+=("$pid")
  pm=$(head -1 "$work/pg/data/postmaster.pid")
  wal0=$(sql otoc "SELECT pg_current_wal_lsn()")
  pg0=$("${bench[@]}" pg-cpu "$pm")
  cpu0=$("${bench[@]}" cpu "${nodes[@]}")
  perf_pid=
  if [[ -n ${PERF_DATA:-} && $run == "$runs" ]]; then
    perf record -a -g -o "$PERF_DATA" >/dev/null 2>&1 &
    perf_pid=$!
  fi
  two=$("${bench[@]}" run-jobs "$first" "$n_jobs")
  if [[ -n $perf_pid ]]; then kill -INT "$perf_pid"; wait "$perf_pid" || true; fi
  cpu1=$("${bench[@]}" cpu "${nodes[@]}")
  kill "${nodes[@]}"
  wait "${nodes[@]}" 2>/dev/null || true  # their backends' statistics are flushed
  sleep 1
  pg1=$("${bench[@]}" pg-cpu "$pm")
  ratio=$(awk -v a="$two" -v b="$one" 'BEGIN {printf "%.2f", a / b}')
  ratios+=("$ratio")
  row "run $run: $n_jobs fig4a jobs, one node, one worker" "$one s (load $(load))"
  row "run $run: the same on two nodes, one worker each" "$two s (load $(load)): ratio $ratio"
  row "run $run: two-node phase, CPU per job" "$(awk -v n="$n_jobs" -v pg="$(awk -v a="$pg0" -v b="$pg1" 'BEGIN {print b - a}')" \
    -v nodes="$(awk -v a="$cpu0" -v b="$cpu1" 'BEGIN {print b - a}')" \
    'BEGIN {printf "PostgreSQL %.1f ms, the nodes %.1f ms (PostgreSQL %.0f%% of both)", pg / n * 1000, nodes / n * 1000, 100 * pg / (pg + nodes)}')"
  # Every transaction of the two-node phase, the client's polls and each NOTIFY included.
  row "run $run: two-node phase, per job" "$(sql "two_$run" "SELECT round(xact_commit::numeric / $n_jobs, 1) || ' commits, ' ||
    round(tup_inserted::numeric / $n_jobs, 1) || ' rows inserted, ' || round(tup_updated::numeric / $n_jobs, 1) || ' updated'
    FROM pg_stat_database WHERE datname = current_database()"), $(sql otoc "SELECT round(pg_wal_lsn_diff(pg_current_wal_lsn(), '$wal0') / $n_jobs / 1000, 1)") kB WAL"
  row "run $run: runs per node" "$(sql "two_$run" "SELECT string_agg(node || ' ' || n, ', ') || '; not succeeded: ' ||
    (SELECT count(*) FROM jobs WHERE status <> 'succeeded') FROM (SELECT node, count(*) n FROM job_runs GROUP BY node ORDER BY node) x")"
done
row "ratio two nodes / one (target <= 0.6)" "median $(printf '%s\n' "${ratios[@]}" | sort -n \
  | awk '{a[NR] = $1} END {print (NR % 2 ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2)}') of ${ratios[*]}"
print_table "scripts/cluster_bench.sh" figure value
