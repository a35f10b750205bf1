#!/usr/bin/env bash
# Installs what otoc needs on Debian 12, and nothing that is already there.
#   scripts/setup.sh          build and run dependencies
#   scripts/setup.sh --test   also what the test suites need (browser, npm packages)
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(build-essential cmake pkg-config libeigen3-dev nlohmann-json3-dev
          libspdlog-dev doctest-dev libcpp-httplib-dev libsqlite3-dev
          curl ca-certificates)
if [[ "${1:-}" == "--test" ]]; then
  packages+=(chromium clang-format)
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
  [[ $(id -u) -eq 0 ]] || sudo_cmd=(sudo)
  "${sudo_cmd[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# Browser-side packages are pinned in static/package.json and its lock file.
if [[ -f static/package-lock.json ]]; then
  if [[ ! -d static/node_modules ]] || [[ static/package-lock.json -nt static/node_modules ]]; then
    (cd static && npm ci --no-audit --no-fund --loglevel=error)
  fi
fi
if [[ "${1:-}" == "--test" && -f tests/e2e/package-lock.json ]]; then
  if [[ ! -d tests/e2e/node_modules ]] || [[ tests/e2e/package-lock.json -nt tests/e2e/node_modules ]]; then
    (cd tests/e2e && npm ci --no-audit --no-fund --loglevel=error)
  fi
fi
