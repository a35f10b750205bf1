#!/bin/sh
# The README's two commands, on a machine that may not have make yet (a bare Debian 12:
# debootstrap --variant=minbase, or a cloud image):
#   ./make.sh run    installs what is missing, builds, starts otoc-server
#   ./make.sh test   installs what is missing, builds, and passes every test
# When make is missing it runs scripts/setup.sh (which installs it with the other build
# dependencies); then it is make with the same arguments, so `make run` and `make test`
# do the same where make is there. Needs only sh, bash and apt.
set -eu
cd "$(dirname "$0")"
if ! command -v make >/dev/null 2>&1; then
  echo "make.sh: make is not installed: running scripts/setup.sh first"
  scripts/setup.sh
  command -v make >/dev/null 2>&1 || { echo "make.sh: scripts/setup.sh did not install make" >&2; exit 1; }
fi
exec make "$@"
