#!/bin/bash
# The official image's start-up, reduced to what docker/compose.cluster.yaml needs: as
# root, make PGDATA the postgres user's and run again as that user; on first start initdb
# with POSTGRES_USER / POSTGRES_PASSWORD and create POSTGRES_DB; then exec the server so that
# it is PID 1 and gets docker stop's signal.
set -euo pipefail
if [[ "${1:-}" != postgres ]]; then exec "$@"; fi

if [[ $(id -u) -eq 0 ]]; then
  install -d -o postgres -g postgres -m 0700 "$PGDATA"
  chown -R postgres:postgres "$PGDATA"
  install -d -o postgres -g postgres -m 2775 /var/run/postgresql
  exec setpriv --reuid=postgres --regid=postgres --init-groups "$0" "$@"
fi

user=${POSTGRES_USER:-postgres}
db=${POSTGRES_DB:-$user}
if [[ ! -s "$PGDATA/PG_VERSION" ]]; then
  if [[ -z "${POSTGRES_PASSWORD:-}" ]]; then
    echo "docker-entrypoint: POSTGRES_PASSWORD is not set (the database would accept no login)" >&2
    exit 1
  fi
  echo "docker-entrypoint: initialising $PGDATA for user $user, database $db"
  initdb -D "$PGDATA" -U "$user" -E UTF8 --locale=C.UTF-8 \
    --auth-local=trust --auth-host=scram-sha-256 --pwfile=<(printf '%s\n' "$POSTGRES_PASSWORD") >/dev/null
  echo "host all all all scram-sha-256" >>"$PGDATA/pg_hba.conf"
  echo "listen_addresses = '*'" >>"$PGDATA/postgresql.conf"
  if [[ "$db" != postgres ]]; then
    echo "CREATE DATABASE \"$db\";" | postgres --single -D "$PGDATA" postgres >/dev/null
  fi
fi
exec "$@"
