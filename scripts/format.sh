#!/usr/bin/env bash
# Formats the whole tree in place; tests/format/check.sh (in `make test`) checks it.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/format-files.sh
clang-format -i "${cpp_files[@]}"
tests/e2e/node_modules/.bin/prettier --write --log-level warn "${web_files[@]}"
