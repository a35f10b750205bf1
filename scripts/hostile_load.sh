#!/usr/bin/env bash
# Hostile load on otoc-server, loopback only, bounded in time. Starts its own server on a
# temporary data directory, then runs these loads one after the other (hostile_load.py),
# each for PHASE seconds, with GET /api/v1/health and GET /api/v1/jobs/{id} probes timed
# throughout:
#   idle      no load (the baseline)
#   streams   STREAMS event streams open on a running job
#   slow      SLOW connections sending one byte every 4 s (a request never ends)
#   long      LONG long jobs submitted (they queue behind the workers)
#   reads     READERS clients fetching a large result over and over
# and prints one table: p50/p99/max of the probes per load, then the server's RSS before
# and after and the stored bytes per job. Exits 1 when a probe went unanswered or a load's
# p99 is not below LIMIT_MS (the reads' only with CHECK_READS=1).
#
# Usage: scripts/hostile_load.sh [--short] [path/to/otoc-server]
#   --short: a few seconds in all (the CTest form); default: the benchmark.
# Environment: PHASE (s), STREAMS, SLOW, LONG, READERS, LIMIT_MS, CHECK_READS.
short=0
if [[ ${1:-} == --short ]]; then
  short=1
  shift
fi
server=${1:-build/bin/otoc-server}
[[ $server == /* ]] || server=$PWD/$server
. "$(dirname "$0")/bench.sh"
need_server
if ((short)); then
  phase=${PHASE:-1} streams=${STREAMS:-200} slow=${SLOW:-100} long=${LONG:-4} readers=${READERS:-2}
  # A starvation bound, not the benchmark's 100 ms: under a parallel ctest on a
  # loaded machine probes take hundreds of ms; the stalls this guards against
  # were 10 s timeouts.
  limit=${LIMIT_MS:-1000} grid_dt=0.1
else
  phase=${PHASE:-10} streams=${STREAMS:-200} slow=${SLOW:-100} long=${LONG:-8} readers=${READERS:-4}
  limit=${LIMIT_MS:-100} grid_dt=0.01
fi

start_server hostile --workers 2 --retention-count 0 --shutdown-grace 0 --log-level warn \
  --max-streams $((streams + 50)) --max-streams-per-client $((streams + 50))
rc=0
timeout --kill-after=10 $((300 + ${phase%.*} * 10)) "$python" scripts/hostile_load.py \
  --port "$port" --pid "$pid" --data "$work/hostile" --phase "$phase" --streams "$streams" \
  --slow "$slow" --long "$long" --readers "$readers" --limit-ms "$limit" --grid-dt "$grid_dt" \
  $([[ ${CHECK_READS:-0} == 1 ]] && echo --check-reads) >"$work/out.tsv" || rc=$?
while IFS=$'\t' read -r kind rest; do
  [[ $kind == row ]] && rows+=("$rest")
done <"$work/out.tsv"
print_table "scripts/hostile_load.sh$( ((short)) && echo ' --short')" \
  load probes "p50 ms" "p99 ms" "max ms" failed
sed -n 's/^note\t//p' "$work/out.tsv"
exit "$rc"
