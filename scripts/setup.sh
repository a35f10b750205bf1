#!/usr/bin/env bash
# Installs what otoc needs on Debian 12, and nothing that is already there, from
# Debian's packages (and the npm packages pinned in package-lock.json files).
# Works on a bare Debian 12 (debootstrap --variant=minbase, as root, or with sudo).
#   scripts/setup.sh          build and run dependencies (make among them)
#   scripts/setup.sh --test   also what the test suites need (browser, clang-format,
#                             git for the format check, npm packages, the Python package's)
#   scripts/setup.sh --python also what the Python package needs (make python)
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(build-essential cmake pkg-config libeigen3-dev liblbfgspp-dev nlohmann-json3-dev
          libspdlog-dev doctest-dev libcpp-httplib-dev libsqlite3-dev libpqxx-dev libssl-dev
          curl ca-certificates)
# The tests start their own PostgreSQL cluster (tests/support/pg_cluster.sh) and nginx
# (the reverse-proxy configuration in docker/ is tested as shipped).
# The Python package (python/): its build (pybind11, setuptools, python3-build, venv) and
# its NumPy; the tests also run its plots, its notebook and tqdm's progress bar.
python_packages=(python3-dev pybind11-dev python3-pybind11 python3-numpy python3-venv
                 python3-setuptools python3-wheel python3-build)
if [[ "${1:-}" == "--test" ]]; then
  packages+=(chromium clang-format git postgresql nginx-light "${python_packages[@]}"
             python3-pandas python3-matplotlib python3-pytest python3-tqdm jupyter-nbconvert
             python3-ipykernel python3-jsonschema)
elif [[ "${1:-}" == "--python" ]]; then
  packages+=("${python_packages[@]}" python3-pandas python3-matplotlib)
fi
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
  "${sudo_cmd[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# playwright-core (tests/e2e/package.json) is pinned to a version that runs on
# Debian 12's Node.js 18; a Node.js from elsewhere must be at least that.
if [[ "${1:-}" == "--test" ]]; then
  node_major=$(node -p 'process.versions.node.split(".")[0]')
  if ((node_major < 18)); then
    echo "setup: Node.js $(node --version) at $(command -v node) is too old: the e2e test needs 18 or later" >&2
    exit 1
  fi
fi

# Browser-side packages are pinned in static/package.json and its lock file.
if [[ -f static/package-lock.json ]]; then
  if [[ ! -d static/node_modules ]] || [[ static/package-lock.json -nt static/node_modules ]]; then
    (cd static && npm ci --no-audit --no-fund --loglevel=error)
  fi
fi
# The test suites' packages: the dashboard's e2e (tests/e2e) and the OpenAPI
# document's linter and typed client (tests/openapi).
for dir in tests/e2e tests/openapi; do
  if [[ "${1:-}" == "--test" && -f $dir/package-lock.json ]]; then
    if [[ ! -d $dir/node_modules ]] || [[ $dir/package-lock.json -nt $dir/node_modules ]]; then
      (cd "$dir" && npm ci --no-audit --no-fund --loglevel=error)
    fi
  fi
done
