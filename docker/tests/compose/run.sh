#!/usr/bin/env bash
# The Compose files with the image: docker/compose.yaml publishes on loopback by default;
# docker/compose.cluster.yaml, its nodes waiting for PostgreSQL's health check, comes up
# with PostgreSQL (postgres:15, on its named volume), an API node published on loopback
# and two worker nodes that publish nothing, all healthy by their own health checks; GET /api/v1/nodes lists them by role, a job submitted to the
# API node is solved by a worker, and `down -v` leaves no volume. A node killed mid-run is
# the C++ cluster test's, run against the image by docker/tests/behaviour.
#   docker/tests/compose/run.sh IMAGE
. "$(dirname "$0")/../lib.sh"
image=${1:?usage: docker/tests/compose/run.sh IMAGE}
read -ra compose <<<"${OTOC_COMPOSE:-docker compose}"
project=otoc-compose-$$
port=$(free_port)
env_file=$(mktemp)
printf 'POSTGRES_PASSWORD=%s\n' "$(head -c 18 /dev/urandom | base64 | tr '+/' '-_')" >"$env_file"
cluster=(env OTOC_IMAGE="$image" OTOC_CLUSTER_ENV="$env_file" OTOC_PUBLISH="127.0.0.1:$port"
         "${compose[@]}" -p "$project" -f docker/compose.cluster.yaml)
cleanup() {  # on a failure, the services' last log lines first
  ((rc == 0)) || "${cluster[@]}" logs --no-color --tail 20 2>&1
  timeout 120 "${cluster[@]}" down -v --timeout 5 >/dev/null 2>&1
  rm -f "$env_file"
}

check "docker/compose.yaml publishes on 127.0.0.1:8080 by default" \
  grep -q '127.0.0.1:8080:8080' <<<"$("${compose[@]}" -f docker/compose.yaml config)"

check "docker/compose.cluster.yaml: the api and worker nodes wait for PostgreSQL's health check" \
  test "$("${cluster[@]}" config | grep -c 'condition: service_healthy')" = 2
t=$SECONDS
timeout 240 "${cluster[@]}" up -d --scale worker=2 >"$env_file.up" 2>&1 || { tail -20 "$env_file.up"; rm -f "$env_file.up"; exit 1; }
rm -f "$env_file.up"
base=http://127.0.0.1:$port
api_up() { [[ $(http GET "$base/api/v1/health") == 200 ]]; }
check "docker/compose.cluster.yaml up: the API node answers on 127.0.0.1:$port ($((SECONDS - t)) s)" until_true 90 api_up
mapfile -t ids < <("${cluster[@]}" ps -q)
all_healthy() { for c in "${ids[@]}"; do healthy "$c" || return 1; done; }
check "all ${#ids[@]} containers turn healthy" until_true 60 all_healthy
check "PostgreSQL runs postgres:15" test "$(docker inspect -f '{{.Config.Image}}' "$("${cluster[@]}" ps -q postgres)")" = postgres:15
check "on the named volume otoc-pg" test "$(docker volume ls -q --filter "name=${project}_otoc-pg")" = "${project}_otoc-pg"
for w in $("${cluster[@]}" ps -q worker); do
  check "worker ${w:0:12} publishes no port" test -z "$(docker port "$w")"
done
roles() { [[ $(http GET "$base/api/v1/nodes") == 200 && $(field '[.nodes[].role] | sort | join(" ")') == "api worker worker" ]]; }
check "GET /api/v1/nodes lists the nodes by role: api worker worker" until_true 20 roles

check "a job submitted to the API node: 202" test "$(http POST "$base/api/v1/jobs" '{"preset": "fig4a"}')" = 202
job=$(field .id)
check "is solved by a worker: succeeded" until_true 120 job_status_is "$base" "$job" succeeded

timeout 120 "${cluster[@]}" down -v --timeout 5 >/dev/null 2>&1
check "compose down -v leaves no volume" test -z "$(docker volume ls -q --filter "name=${project}_")"
