#!/usr/bin/env bash
# Usage: exit_codes.sh PATH/TO/otoc
set -u
otoc=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0 passed=0

# expect STATUS DESCRIPTION -- COMMAND...: runs COMMAND, checks its exit status.
expect() {
  local want=$1 what=$2
  shift 3
  "$@" >"$tmp/out" 2>"$tmp/err"
  local got=$?
  if [[ $got -ne $want ]]; then
    echo "FAIL: $what: exit $got, expected $want"; sed 's/^/  stderr: /' "$tmp/err" | head -3
    failures=$((failures + 1))
  else
    passed=$((passed + 1))
  fi
}
# stderr_has TEXT: the last command's stderr is one line containing TEXT.
stderr_has() {
  if [[ $(wc -l <"$tmp/err") -ne 1 ]] || ! grep -qF -- "$1" "$tmp/err"; then
    echo "FAIL: stderr should be one line naming '$1':"; cat "$tmp/err"
    failures=$((failures + 1))
  else
    passed=$((passed + 1))
  fi
}

expect 0 "help" -- "$otoc" --help
for cmd in solve simulate regime presets preset reproduce bench; do
  expect 0 "$cmd --help" -- "$otoc" "$cmd" --help
done
expect 2 "no command" -- "$otoc"
expect 2 "unknown command" -- "$otoc" frobnicate
expect 0 "presets" -- "$otoc" presets
grep -q '^fig4a ' "$tmp/out" || { echo "FAIL: presets does not list fig4a"; failures=$((failures + 1)); }
expect 2 "unknown preset" -- "$otoc" preset fig9z

# fig4a cut to 2 iterations. The edit is checked, not assumed: if the preset's
# layout changes, sed matches nothing and this fails instead of solving all 20.
"$otoc" preset fig4a | sed 's/"iterations": 20$/"iterations": 2/' >"$tmp/fig4a.json"
grep -q '"iterations": 2$' "$tmp/fig4a.json" ||
  { echo "FAIL: could not set solver.iterations to 2 in the fig4a preset"; failures=$((failures + 1)); }
expect 0 "solve a preset" -- "$otoc" solve "$tmp/fig4a.json"
grep -q '"status":"iterations"' "$tmp/out" || { echo "FAIL: solve printed no result"; failures=$((failures + 1)); }
grep -q '"iterations_done":2,' "$tmp/out" ||
  { echo "FAIL: solve did not stop after the 2 iterations asked for"; failures=$((failures + 1)); }
expect 0 "solve from stdin" -- bash -c "'$otoc' solve - <'$tmp/fig4a.json'"
[[ -s "$tmp/err" ]] && { echo "FAIL: a solve without warnings wrote to stderr:"; cat "$tmp/err"; failures=$((failures + 1)); }
# A result's warnings reach stderr too: fig5b's J is rounding near x = 1.
"$otoc" preset fig5b >"$tmp/fig5b.json"
expect 0 "solve fig5b" -- "$otoc" solve "$tmp/fig5b.json"
stderr_has "otoc: warning: J is 10.2474986 in double but 10.2474343 in extended precision"

# The server's strict JSON reader: duplicates, trailing bytes and
# out-of-range numbers are refused, naming the place.
echo '{"problem": "incentive", "problem": "awareness"}' >"$tmp/dup.json"
expect 2 "duplicate key" -- "$otoc" solve "$tmp/dup.json"
stderr_has "invalid JSON at /problem"
echo '{"problem": "incentive"} {}' >"$tmp/trailing.json"
expect 2 "bytes after the value" -- "$otoc" solve "$tmp/trailing.json"
stderr_has "invalid JSON"
echo '{"solver": {"alpha": 1e309}}' >"$tmp/range.json"
expect 2 "number out of range" -- bash -c "'$otoc' solve - <'$tmp/range.json'"
stderr_has "/solver/alpha"

echo '{"problem": "propaganda", "game": {"A0": [4.5,4,3,3], "theta": -1}, "initial": {"x": 0.5, "n": 0.3, "o": 0.3}}' >"$tmp/bad.json"
expect 2 "invalid field" -- "$otoc" solve "$tmp/bad.json"
stderr_has "/game/theta"
# A numerical breakdown after iterate 1 (forced plain coordinates): exit 1,
# with the last sound iterate's result on standard output.
echo '{"problem": "incentive", "game": {"A0": [5,3.5,3,3]}, "initial": {"x": 0.5, "n": 0.3}, "horizon": 500,
  "solver": {"iterations": 30, "coordinates": "plain", "initial_guess": {"type": "constant", "value": -0.5}}}' >"$tmp/plain.json"
expect 1 "numerical breakdown" -- "$otoc" solve "$tmp/plain.json"
stderr_has "numerical breakdown: the costate overflows in plain coordinates at iteration 2"
grep -q '"iterations_done":1,' "$tmp/out" && grep -q '"status":"breakdown"' "$tmp/out" ||
  { echo "FAIL: a breakdown at k = 2 should print the result of iterate 1"; failures=$((failures + 1)); }
echo '{"problem": ' >"$tmp/broken.json"
expect 2 "malformed JSON" -- "$otoc" solve "$tmp/broken.json"
stderr_has "invalid JSON"
expect 2 "missing file" -- "$otoc" solve "$tmp/nope.json"
stderr_has "cannot read"
expect 2 "a preset's name for a file" -- "$otoc" solve fig4a
stderr_has "the preset's spec is \`otoc preset fig4a\`"
expect 2 "unknown option" -- "$otoc" solve --frob "$tmp/fig4a.json"

expect 0 "regime by flags" -- "$otoc" regime --A0 7,4,3,3 --theta 0.5
grep -q '"label": "OTOC"' "$tmp/out" || { echo "FAIL: regime label"; failures=$((failures + 1)); }
expect 2 "regime bad payoffs" -- "$otoc" regime --A0 7,4,x,3
expect 0 "simulate" -- bash -c "'$otoc' preset fig3-v2 | '$otoc' simulate -"

echo "$passed passed, $failures failed"
[[ $failures -eq 0 ]]
