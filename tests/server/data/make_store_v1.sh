#!/bin/bash
# How store_v1.sql was made: a data directory written by the server as of
# commit 4e73c7d (schema 1, before numbered migrations), with a job in every
# status, then `sqlite3 .dump`. It is kept as it was made, so that the
# migration test opens what an existing installation really holds; rerunning
# this against a newer server makes a different (newer) fixture.
#
# Usage (needs curl, jq and the sqlite3 command-line tool):
#   git worktree add /tmp/otoc-v1 4e73c7d   # then build it as usual
#   tests/server/data/make_store_v1.sh /tmp/otoc-v1/build/bin/otoc-server > store_v1.sql
set -euo pipefail
BIN=$1
D=$(mktemp -d)
trap 'kill -9 $PID 2>/dev/null || true; rm -rf "$D"' EXIT
mkdir -p "$D/static"
"$BIN" --port 0 --data-dir "$D/data" --static-dir "$D/static" --workers 1 \
  --retention-count 0 --log-level warn > "$D/out" 2> "$D/log" &
PID=$!
for _ in $(seq 50); do grep -q listening "$D/out" && break; sleep 0.1; done
U=http://127.0.0.1:$(sed -n 's#.*127.0.0.1:##p' "$D/out")/api/v1
post() { curl -sf -H 'Content-Type: application/json' "$@"; }
id() { jq -r .id; }
wait_status() {  # id regex
  for _ in $(seq 3000); do
    curl -s "$U/jobs/$1" | jq -r .status | grep -qE "$2" && return
    sleep 0.01
  done
  echo "job $1 never matched $2" >&2
  exit 1
}
small='"horizon":10,"after_horizon":0,"solver":{"iterations":2,"dt":0.1}'
# succeeded, one per problem (one with an Idempotency-Key)
A=$(post -d "{\"preset\":\"fig4a\",\"overrides\":{$small}}" "$U/jobs" | id)
wait_status "$A" 'succeeded|failed'
B=$(post -H 'Idempotency-Key: fixture-key-1' -d "{\"preset\":\"fig2a\",\"overrides\":{$small}}" "$U/jobs" | id)
wait_status "$B" 'succeeded|failed'
C=$(post -d '{"preset":"fig5b","overrides":{"horizon":10,"after_horizon":0,"solver":{"iterations":1,"dt":0.1}}}' "$U/jobs" | id)
wait_status "$C" 'succeeded|failed'
# failed: the costate overflows at u_0 in forced plain coordinates
F=$(post -d '{"problem":"awareness","game":{"A0":[7,4,3,3]},"initial":{"x":0.5,"n":0.3,"o":0.3},"horizon":300,"objective":{"C2":1},"solver":{"iterations":3,"coordinates":"plain"}}' "$U/jobs" | id)
wait_status "$F" 'failed'
# cancelled while running: a result with the best control so far
R=$(post -d '{"preset":"fig2a","overrides":{"horizon":300,"solver":{"iterations":100000,"dt":0.1}}}' "$U/jobs" | id)
wait_status "$R" running
curl -s -X DELETE "$U/jobs/$R" > /dev/null
wait_status "$R" cancelled
# running when the server died, a job cancelled while queued, one left queued
L=$(post -d '{"preset":"fig2a","overrides":{"horizon":3000,"solver":{"iterations":100000,"dt":0.1}}}' "$U/jobs" | id)
wait_status "$L" running
Q=$(post -d '{"preset":"fig4a","overrides":{"solver":{"iterations":1}}}' "$U/jobs" | id)
curl -s -X DELETE "$U/jobs/$Q" > /dev/null
W=$(post -d '{"preset":"fig5b","overrides":{"horizon":10,"after_horizon":0,"solver":{"iterations":1,"dt":0.1}}}' "$U/jobs" | id)
sleep 0.5
kill -9 $PID
wait $PID 2>/dev/null || true
echo "-- A data directory of otoc-server at commit 4e73c7d (schema 1), dumped with"
echo "-- sqlite3 .dump; made by make_store_v1.sh. Loaded by test_store.cpp."
sqlite3 "$D/data/otoc.db" .dump
