#!/usr/bin/python3
"""What `otoc` prints, against the codec's JSON Schemas.

Usage: test_cli_schemas.py OTOC CODEC_TOOL

solve (a spec, a preset request, a breakdown), simulate, regime (flags and a preset),
preset NAME for every preset, and sweep as JSON lines (keep summary and full), as CSV
and merged from shards: each document validates against its schema, and a result's
spec_sha256 is the SHA-256 of the RFC 8785 text of the spec it prints.
"""

import csv
import hashlib
import io
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "codec"))
from schema_support import Check, Schemas, node_jcs, run_tool  # noqa: E402

otoc, tool = sys.argv[1], sys.argv[2]
check = Check()
schemas = Schemas(run_tool(tool, "schema"))
work = Path(tempfile.mkdtemp(prefix="otoc-cli-schemas-"))


def run(*args, stdin=None, status=0):
    out = subprocess.run([otoc, *args], input=stdin, capture_output=True, text=True, check=False)
    check(out.returncode == status, f"otoc {' '.join(args)}: exit {out.returncode}, expected "
                                    f"{status}: {out.stderr.strip()[:300]}")
    return out.stdout


def valid(name, doc, what):
    errors = schemas.errors(name, doc)
    return check(not errors, f"{what}: not a {name}: {errors[:3]}")


def write(name, doc):
    path = work / name
    path.write_text(json.dumps(doc))
    return str(path)


printed_specs = []  # (spec, spec_sha256) of every result printed with its spec


def result_with_spec(text, result_schema, spec_schema, what):
    doc = json.loads(text)
    spec = doc.pop("spec", None)
    check(spec is not None, f"{what}: no spec")
    valid(result_schema, doc, what)
    valid(spec_schema, spec, what + " (its spec)")
    printed_specs.append((spec, doc.get("spec_sha256"), what))
    return doc


# solve: a spec file, a preset request on standard input, a breakdown (exit 1).
fig4a = json.loads(run("preset", "fig4a"))
fig4a["solver"]["iterations"] = 2
fig4a["horizon"] = 5
r = result_with_spec(run("solve", write("fig4a.json", fig4a)), "SolveResult", "ProblemSpec",
                     "otoc solve")
check(r["iterations_done"] == 2, "otoc solve did 2 iterations")
preset = {"preset": "fig2a", "overrides": {"horizon": 5, "solver": {"iterations": 2}}}
result_with_spec(run("solve", "-", stdin=json.dumps(preset)), "SolveResult", "ProblemSpec",
                 "otoc solve of a preset request")
multi = dict(fig4a, solver={"iterations": 1, "starts": [{"type": "zero"},
                                                        {"type": "constant", "value": 0.5}]})
m = result_with_spec(run("solve", write("multi.json", multi)), "SolveResult", "ProblemSpec",
                     "otoc solve, multi-start")
check(len(m.get("starts", [])) == 2, "a multi-start result lists its starts")
breakdown = {"problem": "incentive", "game": {"A0": [5, 3.5, 3, 3]},
             "initial": {"x": 0.5, "n": 0.3}, "horizon": 500,
             "solver": {"iterations": 30, "coordinates": "plain",
                        "initial_guess": {"type": "constant", "value": -0.5}}}
b = result_with_spec(run("solve", write("breakdown.json", breakdown), status=1), "SolveResult",
                     "ProblemSpec", "otoc solve that breaks down")
check(b["status"] == "breakdown" and "breakdown" in b, "a breakdown says what broke down")
bad = {"preset": "fig4a", "overrides": {"game": {"theta": -1}}}
run("solve", write("bad.json", bad), status=2)

# simulate, regime.
sim = json.loads(run("preset", "fig3-v2"))
sim["horizon"] = 5
result_with_spec(run("simulate", write("sim.json", sim)), "SimulationResult", "SimulationSpec",
                 "otoc simulate")
valid("RegimeResult", json.loads(run("regime", "--A0", "7,4,3,3", "--theta", "0.5")),
      "otoc regime by flags")
valid("RegimeResult", json.loads(run("regime", write("regime.json", {"preset": "fig5b"}))),
      "otoc regime of a preset")

# every preset's spec
for line in run("presets").splitlines():
    name, kind = line.split()[:2]
    valid("ProblemSpec" if kind == "solve" else "SimulationSpec",
          json.loads(run("preset", name)), f"otoc preset {name}")

# sweeps: JSON lines (summary, full), CSV with the same columns, shards merged.
sweep = {"base": {"preset": "fig4a", "overrides": {"horizon": 2, "after_horizon": 0}},
         "axes": [{"path": "/objective/C2", "values": [0.5, 1]},
                  {"path": "/game/theta", "linspace": [0.4, 0.6, 2]}]}
path = write("sweep.json", sweep)
lines = [json.loads(line) for line in run("sweep", path, "--threads", "2").splitlines()]
check(len(lines) == 4, "a 2 x 2 sweep has 4 rows")
for row in lines:
    valid("SweepRow", row, f"otoc sweep row {row.get('index')}")
full = dict(sweep, keep="full")
for row in [json.loads(line) for line in run("sweep", write("full.json", full)).splitlines()]:
    valid("SweepRow", row, f"otoc sweep keep full, row {row.get('index')}")
    check("result" in row, "a keep full row carries its result")
    printed_specs.append((None, row["result"]["spec_sha256"], "keep full"))
    check(row["result"]["spec_sha256"] == row["spec_sha256"], "a row's hash is its result's")
table = list(csv.reader(io.StringIO(run("sweep", path, "--format", "csv"))))
check(table[0] == list(lines[0].keys()), f"the CSV header {table[0]} is the rows' columns")
for cells, row in zip(table[1:], lines):
    for cell, (column, value) in zip(cells, row.items()):
        if column in ("solve_ms",):  # each run's own time
            continue
        want = "" if value is None else value if isinstance(value, str) else json.dumps(
            value, separators=(",", ":"))
        if isinstance(value, float):
            check(float(cell) == value, f"CSV {column} {cell} is the row's {value}")
        else:
            check(cell == want, f"CSV {column} {cell!r} is the row's {want!r}")
shards = [run("sweep", path, "--shard", f"{i}/2") for i in range(2)]
for i, text in enumerate(shards):
    (work / f"s{i}.jsonl").write_text(text)
merged = [json.loads(line) for line in
          run("sweep-merge", str(work / "s0.jsonl"), str(work / "s1.jsonl")).splitlines()]
check([r["index"] for r in merged] == [0, 1, 2, 3], "sweep-merge gives the rows in order")
for row in merged:
    valid("SweepRow", row, f"otoc sweep-merge row {row['index']}")

# provenance: the hash is the SHA-256 of the printed spec's canonical text.
with_spec = [(s, h, w) for s, h, w in printed_specs if s is not None]
texts = node_jcs([s for s, _, _ in with_spec])
for (spec, digest, what), text in zip(with_spec, texts):
    check(hashlib.sha256(text.encode()).hexdigest() == digest,
          f"{what}: spec_sha256 {digest} is not the SHA-256 of its spec's RFC 8785 text")
version = run("--version").strip()
check(version == f"otoc {r['otoc_version']} ({r['otoc_commit']})",
      f"otoc --version {version!r} names the version and commit results carry")
print(f"{len(with_spec)} printed specs hash as their results say; {version}")
check.finish()
