#!/bin/bash
# How store_490144a.sql and pg_490144a.sql were made: what the server of commit
# 490144a stored (SQLite schema 4, PostgreSQL schema 5, results in compact
# form, sweeps in chunks) with a job in every status and sweeps finished,
# cancelled and unfinished, left by kill -9, then `sqlite3 .dump` and
# `pg_dump --inserts`. Kept as made, so that the migration tests open what an
# installation of that release really holds.
#
# Usage (needs curl, jq, sqlite3, pg_dump and PostgreSQL's server binaries):
#   tests/server/data/make_store_490144a.sh /path/to/490144a/otoc-server tests/server/data
set -euo pipefail
BIN=$1
OUT=$2
HERE=$(cd "$(dirname "$0")" && pwd)
D=$(mktemp -d)
chmod 755 "$D"  # as root the PostgreSQL cluster below belongs to the postgres user
PID=
trap '[[ -n $PID ]] && kill -9 $PID 2>/dev/null; "$HERE/../../support/pg_cluster.sh" stop "$D/pg" >/dev/null 2>&1 || true; rm -rf "$D"' EXIT
mkdir -p "$D/static"

post() { curl -sf -H 'Content-Type: application/json' "$@"; }
id() { jq -r .id; }
wait_status() {  # job|sweep id regex
  for _ in $(seq 3000); do
    curl -s "$U/$1s/$2" | jq -r .status | grep -qE "$3" && return
    sleep 0.01
  done
  echo "$1 $2 never matched $3" >&2
  exit 1
}

# fill FLAGS...: a server of 490144a on a fresh store, a job and sweep in every
# state, then kill -9.
fill() {
  "$BIN" --port 0 --static-dir "$D/static" --workers 1 --express-work 0 --retention-count 0 \
    --log-level warn "$@" >"$D/out" 2>"$D/log" &
  PID=$!
  for _ in $(seq 100); do grep -q listening "$D/out" && break; sleep 0.1; done
  U=http://127.0.0.1:$(sed -n 's#.*127.0.0.1:\([0-9]*\).*#\1#p' "$D/out")/api/v1
  small='"horizon":10,"after_horizon":0,"solver":{"iterations":2,"dt":0.1}'
  # succeeded, one per problem (one with an Idempotency-Key)
  A=$(post -d "{\"preset\":\"fig4a\",\"overrides\":{$small}}" "$U/jobs" | id)
  wait_status job "$A" 'succeeded'
  B=$(post -H 'Idempotency-Key: fixture-key-1' -d "{\"preset\":\"fig2a\",\"overrides\":{$small}}" "$U/jobs" | id)
  wait_status job "$B" 'succeeded'
  C=$(post -d '{"preset":"fig5b","overrides":{"horizon":10,"after_horizon":5,"solver":{"iterations":1,"dt":0.1}}}' "$U/jobs" | id)
  wait_status job "$C" 'succeeded'
  # failed: the costate overflows at u_0 in forced plain coordinates
  F=$(post -d '{"problem":"awareness","game":{"A0":[7,4,3,3]},"initial":{"x":0.5,"n":0.3,"o":0.3},"horizon":300,"objective":{"C2":1},"solver":{"iterations":3,"coordinates":"plain"}}' "$U/jobs" | id)
  wait_status job "$F" 'failed'
  # cancelled while running: a result with the best control so far
  R=$(post -d '{"preset":"fig2a","overrides":{"horizon":300,"solver":{"iterations":100000,"dt":0.1}}}' "$U/jobs" | id)
  wait_status job "$R" running
  sleep 0.3
  curl -s -X DELETE "$U/jobs/$R" >/dev/null
  wait_status job "$R" cancelled
  # sweeps: one finished (summary rows), one keep = full, one with a key, cancelled
  S=$(post -H 'Idempotency-Key: fixture-sweep-1' -d "{\"base\":{\"preset\":\"fig4a\",\"overrides\":{$small}},\"axes\":[{\"path\":\"/game/theta\",\"linspace\":[0.3,0.9,4]},{\"path\":\"/objective/C2\",\"values\":[0.01,0.1]}]}" "$U/sweeps" | id)
  wait_status sweep "$S" succeeded
  K=$(post -d "{\"base\":{\"preset\":\"fig2a\",\"overrides\":{$small}},\"keep\":\"full\",\"axes\":[{\"path\":\"/game/theta\",\"values\":[0.4,0.6]}]}" "$U/sweeps" | id)
  wait_status sweep "$K" succeeded
  # running when the server died, and behind it (jobs go first): a job cancelled
  # while queued, a job and a sweep left queued, a sweep cancelled while queued
  L=$(post -d '{"preset":"fig2a","overrides":{"horizon":3000,"solver":{"iterations":100000,"dt":0.1}}}' "$U/jobs" | id)
  wait_status job "$L" running
  Q=$(post -d '{"preset":"fig4a","overrides":{"solver":{"iterations":1}}}' "$U/jobs" | id)
  curl -s -X DELETE "$U/jobs/$Q" >/dev/null
  post -d '{"preset":"fig5b","overrides":{"horizon":10,"after_horizon":0,"solver":{"iterations":1,"dt":0.1}}}' "$U/jobs" >/dev/null
  post -d "{\"base\":{\"preset\":\"fig4a\",\"overrides\":{$small}},\"axes\":[{\"path\":\"/game/theta\",\"values\":[0.5,0.7,0.8]}]}" "$U/sweeps" >/dev/null
  X=$(post -d "{\"base\":{\"preset\":\"fig4a\",\"overrides\":{$small}},\"axes\":[{\"path\":\"/game/theta\",\"values\":[0.5]}]}" "$U/sweeps" | id)
  curl -s -X DELETE "$U/sweeps/$X" >/dev/null
  sleep 0.5
  kill -9 $PID
  wait $PID 2>/dev/null || true
  PID=
}

fill --data-dir "$D/data"
{
  echo "-- A data directory of otoc-server at commit 490144a (schema 4), dumped with"
  echo "-- sqlite3 .dump; made by make_store_490144a.sh. Loaded by test_store.cpp."
  sqlite3 "$D/data/otoc.db" .dump
  echo "PRAGMA user_version = $(sqlite3 "$D/data/otoc.db" 'PRAGMA user_version');"
} >"$OUT/store_490144a.sql"

url=$("$HERE/../../support/pg_cluster.sh" start "$D/pg" | tail -1)
fill --data-dir "$D/unused" --database-url "$url"
{
  echo "-- A database of otoc-server at commit 490144a (schema 5), dumped with"
  echo "-- pg_dump --inserts; made by make_store_490144a.sh. Loaded by test_pg.cpp."
  # Without psql's meta-commands (\restrict): the test runs it as plain SQL.
  pg_dump --inserts --no-owner --no-privileges "$url" | grep -v -e '^--' -e '^$' -e '^\\'
} >"$OUT/pg_490144a.sql"
