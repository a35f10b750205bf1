#!/usr/bin/env bash
# Fails when any tracked source file differs from what its formatter would
# write: clang-format (.clang-format) for C++, Prettier (.prettierrc.json,
# pinned in tests/e2e/package.json) for the dashboard's JavaScript, CSS, HTML.
# Fix with: scripts/format.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
source scripts/format-files.sh
status=0
if ! clang-format --dry-run -Werror "${cpp_files[@]}"; then
  echo "format: C++ files differ from clang-format's output (run scripts/format.sh)" >&2
  status=1
fi
if ! tests/e2e/node_modules/.bin/prettier --check --log-level warn "${web_files[@]}"; then
  echo "format: web files differ from Prettier's output (run scripts/format.sh)" >&2
  status=1
fi
((status == 0)) && echo "format: ${#cpp_files[@]} C++ and ${#web_files[@]} web files formatted"
exit $status
