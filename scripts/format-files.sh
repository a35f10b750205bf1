# The files each formatter owns (sourced by scripts/format.sh and tests/format/check.sh).
mapfile -t cpp_files < <(git ls-files --cached --others --exclude-standard -- '*.cpp' '*.hpp')
mapfile -t web_files < <(git ls-files --cached --others --exclude-standard -- 'static/js/*.js' 'static/*.html' \
  'static/css/*.css' 'tests/e2e/*.mjs' 'tests/openapi/*.mjs' 'tests/openapi/*.ts')
