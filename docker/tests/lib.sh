# Sourced by docker/tests/*/run.sh: the few helpers the checks share. Each check prints
# `ok: WHAT` or `FAIL: WHAT` and the first failure ends its script with exit status 1, as
# in docker-library/official-images' test/tests/*/run.sh.
set -euo pipefail
cd "$(dirname "$0")/../../.."
command -v docker >/dev/null || { echo "no docker client: source the env file of docker/provision.sh" >&2; exit 1; }
body=$(mktemp)
# A script's own clean-up, if it defines one, runs first.
trap 'rc=$?; set +e; declare -F cleanup >/dev/null && cleanup; rm -f "$body"; exit $rc' EXIT

check() {  # check WHAT COMMAND...
  local what=$1
  shift
  if "$@"; then echo "ok: $what"; else echo "FAIL: $what" >&2; exit 1; fi
}
http() {  # http METHOD URL [JSON]: prints the status (000: no answer); the body in $body
  local args=(-s -o "$body" -w '%{http_code}' --max-time 10 -X "$1")
  [[ -n ${3:-} ]] && args+=(-H 'Content-Type: application/json' --data-binary "$3")
  curl "${args[@]}" "$2" || true
}
field() { jq -r "$1" "$body"; }  # field FILTER: of the last answer's body
free_port() {  # a loopback port nothing listens on
  local p
  for _ in $(seq 1 50); do
    p=$((20000 + RANDOM % 20000))
    (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null || { echo "$p"; return; }
  done
  return 1
}
until_true() {  # until_true SECONDS COMMAND...: polls every half second
  local end=$((SECONDS + $1))
  shift
  until "$@"; do
    ((SECONDS < end)) || return 1
    sleep 0.5
  done
}
healthy() { [[ $(docker inspect -f '{{.State.Health.Status}}' "$1") == healthy ]]; }
job_status_is() {  # job_status_is BASE ID REGEX
  [[ $(http GET "$1/api/v1/jobs/$2") == 200 ]] && [[ $(field .status) =~ ^($3)$ ]]
}
