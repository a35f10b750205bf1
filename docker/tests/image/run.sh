#!/usr/bin/env bash
# The image as shipped: its size, user, port and health check; otoc-server as PID 1 and
# not root; the dashboard with its uPlot; fig4a solved through the published loopback
# port as the image's own CLI solves it; `docker stop` with a job running ends the server
# cleanly within docker stop's 10 s on the image's defaults; the store on the named volume
# outlives the container, with the stopped job queued again.
#   docker/tests/image/run.sh IMAGE
. "$(dirname "$0")/../lib.sh"
image=${1:?usage: docker/tests/image/run.sh IMAGE}
name=otoc-image-$$
volume=otoc-image-$$
cleanup() {  # on a failure, the containers' last log lines first
  local c
  for c in "$name" "$name-2"; do
    docker inspect "$c" >/dev/null 2>&1 || continue
    ((rc == 0)) || docker logs --tail 20 "$c" 2>&1 | sed "s/^/$c: /"
    docker rm -f "$c" >/dev/null 2>&1
  done
  docker volume rm -f "$volume" >/dev/null 2>&1
}

size=$(docker image inspect -f '{{.Size}}' "$image")
check "image size $((size / 1000000)) MB < 150 MB" test "$size" -lt 150000000
user=$(docker image inspect -f '{{.Config.User}}' "$image")
check "the image's user is not root ($user)" test -n "$user" -a "${user%%:*}" != root -a "${user%%:*}" != 0
check "the image exposes 8080/tcp" grep -q '"8080/tcp"' <<<"$(docker image inspect -f '{{json .Config.ExposedPorts}}' "$image")"

start() {  # start NAME: on the volume, published on a loopback port; sets base
  docker run -d --name "$1" -p 127.0.0.1::8080 -v "$volume:/var/lib/otoc" --health-interval 1s "$image" >/dev/null
  base=http://$(docker port "$1" 8080/tcp | grep -m1 '^127\.0\.0\.1:')
  check "$1 turns healthy by the image's HEALTHCHECK" until_true 60 healthy "$1"
}
start "$name"
check "otoc-server is PID 1 in the container" test "$(docker exec "$name" cat /proc/1/comm)" = otoc-server
check "the server does not run as root" test "$(docker exec "$name" id -u)" != 0
check "the dashboard is served at /" test "$(http GET "$base/")" = 200
check "uPlot is served from static/node_modules" test "$(http GET "$base/node_modules/uplot/dist/uPlot.iife.min.js")" = 200

check "POST /api/v1/jobs with the fig4a preset: 202" test "$(http POST "$base/api/v1/jobs" '{"preset": "fig4a"}')" = 202
job=$(field .id)
check "job $job succeeds" until_true 120 job_status_is "$base" "$job" succeeded
http GET "$base/api/v1/jobs/$job/result" >/dev/null
J=$(field .J)
cli=$(docker run --rm --entrypoint bash "$image" -c 'otoc preset fig4a | otoc solve -' | jq -r .J)
check "its J ($J) is the image's CLI's, bit for bit ($cli)" test "$J" = "$cli"
check "its J is within 0.5 % of the paper's 8.629" awk -v J="$J" 'BEGIN {exit !(J > 8.629 * 0.995 && J < 8.629 * 1.005)}'

# Long by construction: alpha = 1e-300 makes every line search run to its end.
long='{"preset": "fig2a", "overrides": {"horizon": 3000, "solver": {"iterations": 30000, "dt": 0.01, "alpha": 1e-300}}}'
http POST "$base/api/v1/jobs" "$long" >/dev/null
running=$(field .id)
check "a long job runs" until_true 60 job_status_is "$base" "$running" running
t=$SECONDS
docker stop "$name" >/dev/null
code=$(docker inspect -f '{{.State.ExitCode}}' "$name")
check "docker stop: the server exits $code within docker stop's 10 s ($((SECONDS - t)) s)" \
  test "$code" = 0 -a $((SECONDS - t)) -le 10
docker rm "$name" >/dev/null

start "$name-2"
check "a new container on the same volume has the finished job" test "$(http GET "$base/api/v1/jobs/$job/result")" = 200
check "with the same J" test "$(field .J)" = "$J"
check "and the stopped job queued again" job_status_is "$base" "$running" 'queued|running'
check "DELETE cancels it" grep -qxE '200|202|204' <<<"$(http DELETE "$base/api/v1/jobs/$running")"
