#!/usr/bin/env bash
# Installs what otoc needs on Debian 12, and nothing that is already there, from
# Debian's packages (and the npm packages pinned in package-lock.json files).
# Works on a bare Debian 12 (debootstrap --variant=minbase, as root, or with sudo).
#   scripts/setup.sh                 build and run dependencies (make among them)
#   scripts/setup.sh --test          also what the test suites need
#   scripts/setup.sh --python        also what the Python package needs (make python)
#   scripts/setup.sh --print LIST..  prints the named lists below (docker/Dockerfile
#                                    installs `build` from here, and `database` for its tests)
set -euo pipefail
cd "$(dirname "$0")/.."

# The Debian packages, one list per purpose: a new dependency goes into the list of
# what needs it, and `make test`, CI and the image's build stage follow.
# build: compile otoc, otoc-server and their tests.
build=(build-essential cmake pkg-config libeigen3-dev liblbfgspp-dev nlohmann-json3-dev
       libspdlog-dev doctest-dev libcpp-httplib-dev libsqlite3-dev libpqxx-dev libssl-dev)
# run: what the README's commands use beside the build (curl for the health check).
run=(curl ca-certificates)
# database: the store tests start a PostgreSQL cluster of their own
# (tests/support/pg_cluster.sh).
database=(postgresql)
# python: the Python package (python/): its build (pybind11, setuptools, python3-build,
# venv), its NumPy, and the pandas and Matplotlib its tables and plots use.
python=(python3-dev pybind11-dev python3-pybind11 python3-numpy python3-venv python3-setuptools
        python3-wheel python3-build python3-pandas python3-matplotlib)
# test: the rest of the suites: Debian's Python for the scripts they run, nginx in front
# of the server (docker/nginx.conf as shipped), the format check (clang-format, git),
# the browser tests (chromium), the Python package's tests (pytest, its notebook, tqdm's
# progress bar), the schema checks (jsonschema).
test=(python3 nginx-light clang-format git chromium python3-pytest python3-tqdm
      jupyter-nbconvert python3-ipykernel python3-jsonschema)

if [[ ${1:-} == --print ]]; then
  shift
  for list in "$@"; do
    [[ $list =~ ^(build|run|database|python|test)$ ]] || { echo "setup: no list $list" >&2; exit 2; }
    declare -n names=$list
    printf '%s\n' "${names[@]}"
  done
  exit 0
fi
testing=0
[[ ${1:-} == --test ]] && testing=1

packages=("${build[@]}" "${run[@]}")
((testing)) && packages+=("${database[@]}" "${python[@]}" "${test[@]}")
[[ ${1:-} == --python ]] && packages+=("${python[@]}")
# Node.js may come from elsewhere than Debian (with its own npm, which
# Debian's npm package conflicts with): ask for the commands, not packages.
command -v node >/dev/null || packages+=(nodejs)
command -v npm >/dev/null || packages+=(npm)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  sudo_cmd=()
  if [[ $(id -u) -ne 0 ]]; then
    command -v sudo >/dev/null || { echo "setup: run as root, or install sudo: apt-get needs root" >&2; exit 1; }
    sudo_cmd=(sudo)
  fi
  # Another apt at work (CI provisions Docker beside the build) is waited for.
  apt=(apt-get -qq -o DPkg::Lock::Timeout=600)
  "${sudo_cmd[@]}" "${apt[@]}" update
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" "${apt[@]}" install -y --no-install-recommends "${missing[@]}" >/dev/null
fi

# playwright-core (tests/e2e/package.json) is pinned to a version that runs on
# Debian 12's Node.js 18; a Node.js from elsewhere must be at least that.
if ((testing)); then
  node_major=$(node -p 'process.versions.node.split(".")[0]')
  if ((node_major < 18)); then
    echo "setup: Node.js $(node --version) at $(command -v node) is too old: the e2e test needs 18 or later" >&2
    exit 1
  fi
fi

# npm packages, each directory's pinned in its package-lock.json: the dashboard's
# (static/, served) always, the test suites' with --test: the dashboard's e2e and the
# OpenAPI document's linter and typed client.
npm_dirs=(static)
((testing)) && npm_dirs+=(tests/e2e tests/openapi)
for d in "${npm_dirs[@]}"; do
  if [[ -f $d/package-lock.json ]] && [[ ! -d $d/node_modules || $d/package-lock.json -nt $d/node_modules ]]; then
    (cd "$d" && npm ci --no-audit --no-fund --loglevel=error)
  fi
done
