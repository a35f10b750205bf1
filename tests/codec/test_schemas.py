#!/usr/bin/python3
"""The codec's JSON Schemas against what the codec reads and writes.

Usage: test_schemas.py CODEC_TOOL REJECTIONS_JSON

- The bundle is a JSON Schema by the 2020-12 meta-schema.
- Every document the codec writes (codec_tool samples: results of every problem and
  method, multi-starts, a cancel, a restart, breakdowns, simulations, regimes, summaries,
  sweep documents, rows and tables, defaults, field errors) validates against its schema.
- Removing any one member from any schema makes some document fail: no member is
  described without being written.
- Every document of data/rejections.json gets the codec errors it lists (the messages
  and pointers of the contract), and its schema rejects exactly those marked
  schema_rejects (the others break a rule across fields, which a schema cannot state).
- Random edits of valid documents: whatever the codec accepts, the schema accepts.
- A solved spec's hash is SHA-256 of its RFC 8785 text, and that text is what an
  independent JCS (Node's JSON.stringify over sorted keys) writes.
"""

import hashlib
import json
import random
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from schema_support import (Check, Schemas, node_jcs, object_schemas, run_tool,  # noqa: E402
                            shrink)

tool, rejections_file = sys.argv[1], sys.argv[2]
check = Check()
schemas = Schemas(run_tool(tool, "schema"))
samples = run_tool(tool, "samples")
rejections = json.loads(Path(rejections_file).read_text())["cases"]

# The schema each kind of request in rejections.json is read with.
REQUEST = {"problem": "ProblemRequest", "simulation": "SimulationRequest",
           "regime": "RegimeRequest", "sweep": "SweepDocument"}

# ------------------------------------------------ what the codec writes, validated
# The codec's own error lists are documents it writes too.
parsed = run_tool(tool, "parse", {"cases": rejections})
samples.setdefault("FieldErrors", [])
for case, got in zip(rejections, parsed):
    if got == "accepted":
        samples.setdefault(REQUEST[case["kind"]], []).append(case["doc"])
    else:
        samples["FieldErrors"].append(got)

documents = 0
for name, docs in sorted(samples.items()):
    for i, doc in enumerate(docs):
        errors = schemas.errors(name, doc)
        check(not errors, f"{name} sample {i} does not validate: {errors[:3]}")
        documents += 1
print(f"{documents} documents the codec wrote or accepted validate against their schemas "
      f"({len(samples)} named; {len(schemas.names())} schemas in all)")
for must in ["SolveResult", "SolveSummary", "SweepRow", "SweepTable", "SimulationResult",
             "RegimeResult", "Defaults", "FieldErrors", "Iterate", "SolveStats", "Restart",
             "StartOutcome", "SweepDocument", "ProblemSpec", "SimulationSpec", "RegimeRequest"]:
    check(samples.get(must), f"no sample of {must}")

# ------------------------------------------- every member of every schema is load-bearing
# A schema's samples are those of every name whose schema refers to it, directly or not.
def refs(node):
    if isinstance(node, dict):
        for k, v in node.items():
            if k == "$ref" and isinstance(v, str) and v.startswith("#/$defs/"):
                yield v[len("#/$defs/"):]
            else:
                yield from refs(v)
    elif isinstance(node, list):
        for v in node:
            yield from refs(v)


defs = schemas.bundle["$defs"]
reaches = {name: set(refs(schema)) | {name} for name, schema in defs.items()}
changed = True
while changed:
    changed = False
    for name in reaches:
        more = set().union(*(reaches[r] for r in reaches[name])) - reaches[name]
        if more:
            reaches[name] |= more
            changed = True

unreached = [d for d in defs if d != "SweepCsv" and not any(d in reaches[n] for n in samples)]
check(not unreached, f"schemas no sample reaches: {unreached}")

small = {name: [shrink(d) for d in docs] for name, docs in samples.items()}
members = 0
survivors = []
for def_name in sorted(defs):
    users = [n for n in small if def_name in reaches.get(n, ())]
    for path, node in object_schemas(defs[def_name], ("$defs", def_name)):
        for key in list(node["properties"]):
            members += 1
            mutant = schemas.without(path, key)
            caught = any(not mutant.validator(n).is_valid(d) for n in users for d in small[n])
            if not caught:
                survivors.append("/".join(map(str, path[1:])) + "/" + key)
check(not survivors, f"members no document needs (removing them fails nothing): {survivors}")
print(f"removing any one of {members} members from the schemas fails a document "
      f"({len(survivors)} do not)")

# --------------------------------------- the codec's rejections, and the schema's share
got_same = 0
schema_rejects = {True: 0, False: 0}
for case, got in zip(rejections, parsed):
    what = f"{case['kind']}: {case['note']}"
    if check(got == case["errors"], f"{what}: the codec says {got}, the contract {case['errors']}"):
        got_same += 1
    if case["errors"] == "accepted":
        continue
    rejected = not schemas.validator(REQUEST[case["kind"]]).is_valid(case["doc"])
    schema_rejects[rejected] += 1
    check(rejected == case["schema_rejects"],
          f"{what}: the schema {'rejects' if rejected else 'accepts'} it, the data says "
          f"schema_rejects = {case['schema_rejects']}")
total = schema_rejects[True] + schema_rejects[False]
print(f"{got_same} of {len(rejections)} documents get the codec's listed errors; "
      f"of its {total} rejections the schema rejects {schema_rejects[True]}, "
      f"and {schema_rejects[False]} break a rule across fields")

# ---------------------------------------- random edits: the schema never refuses more
rng = random.Random(20251222)
POOL = [-1, 0, 0.5, 1, 2, 1e9, -1e-9, 2.5, "x", "zero", "incentive", "lbfgsb", "grid", None,
        True, [], {}, [1, 2, 3, 4], [0.5], {"type": "constant", "value": 0.5}]
seeds = [("problem", d) for d in samples["ProblemSpec"][:12]] + \
        [("simulation", d) for d in samples["SimulationSpec"][:6]] + \
        [("regime", d) for d in samples["RegimeRequest"]] + \
        [("sweep", d) for d in samples["SweepDocument"]]
seeds = [(k, shrink(d, 100)) for k, d in seeds]


def places(doc, path=()):
    yield path
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from places(v, path + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from places(v, path + (i,))


def edited(doc):
    doc = json.loads(json.dumps(doc))
    where = rng.choice([p for p in places(doc) if p])
    parent = doc
    for p in where[:-1]:
        parent = parent[p]
    how = rng.random()
    if how < 0.2 and isinstance(parent, dict):
        del parent[where[-1]]
    elif how < 0.3 and isinstance(parent, dict):
        parent[rng.choice(["zeta", "values", "value", "threshold", "o", "gamma", "target"])] = \
            rng.choice(POOL)
    else:
        parent[where[-1]] = rng.choice(POOL)
    return doc


fuzz = [{"kind": k, "doc": edited(d)} for k, d in seeds for _ in range(60)]
verdicts = run_tool(tool, "parse", {"cases": fuzz})
accepted = caught = refused = 0
for case, got in zip(fuzz, verdicts):
    valid = schemas.validator(REQUEST[case["kind"]]).is_valid(case["doc"])
    if got == "accepted":
        accepted += 1
        check(valid, f"the codec accepts but the schema refuses {json.dumps(case)[:400]}: "
                     f"{schemas.errors(REQUEST[case['kind']], case['doc'])[:2]}")
    else:
        refused += 1
        caught += not valid
print(f"{len(fuzz)} random edits: the codec accepts {accepted}, all valid by the schema; "
      f"of its {refused} rejections the schema rejects {caught}")

# ----------------------------------------------------- provenance: the spec's hash
specs = [case["doc"] for case in rejections
         if case["kind"] == "problem" and case["errors"] == "accepted"] + samples["ProblemSpec"]
solved = run_tool(tool, "canonical", [shrink(s, 10**7) for s in specs])
theirs = node_jcs([s["spec"] for s in solved])
for s, text in zip(solved, theirs):
    check(s["text"] == text, f"canonical text {s['text'][:200]} is not JCS's {text[:200]}")
    check(hashlib.sha256(s["text"].encode()).hexdigest() == s["provenance"]["spec_sha256"],
          f"spec_sha256 of {s['text'][:100]} is not SHA-256 of its canonical text")
results = [r for r in samples["SolveResult"]]
hashes = {s["provenance"]["spec_sha256"] for s in solved}
check(all(r["otoc_version"] == solved[0]["provenance"]["otoc_version"] for r in results),
      "every result names this build's version")
check(all(r["spec_sha256"] in hashes for r in results), "a result's spec hash is its spec's")
# Numbers in every range ECMAScript writes differently, and keys by UTF-16 order.
numbers = [0, -0.0, 1, -1, 0.1, 1e21, 1e20, 1e-7, 1e-6, 123e-20, 5e-324, 1.7976931348623157e308,
           333333333.3333333, 2 ** 53, 2 ** 53 + 2, 4.5, 0.002, 100, 1e-300, 98765.4321]
numbers += [rng.uniform(-1, 1) * 10 ** rng.randint(-30, 30) for _ in range(400)]
values = [numbers, {"b": 1, "a": [2.0, {"\u00e9": 1, "z": 2, "\U0001F600": 3, "\uff61": 4}],
                    "q\"\\\n\u0001": "\u2028 x"}]
ours = run_tool(tool, "jcs", values)
check(ours == node_jcs(values), f"canonical text differs from JCS's: {ours} vs {node_jcs(values)}")
print(f"{len(solved)} solved specs and {len(numbers)} numbers: the canonical text is JCS's, "
      "the hash its SHA-256")

check.finish()
