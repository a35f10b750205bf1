#!/usr/bin/python3
"""Continuation against cold starts on one sweep: total passes, convergence,
and J where both converged.

usage: scripts/sweep_continuation.py OTOC SWEEP.json [--threads N]

SWEEP.json's base must set solver.iterations (in its spec, or its preset's
overrides). Runs it twice with `otoc sweep`: with warm_start
"continuation", and cold: the same points each a chain of its own (a last
axis /solver/iterations of the base's one value, so every point starts from
the base's start, as a cold sweep's does, bit for bit, and its row carries
its passes). Prints the passes (forward + backward + gradient) of each,
their ratio, the share of converged points of each, and over the points
where both converged the largest relative difference of J and how many
differ by more than 1e-7 (another local optimum).
"""
import copy
import json
import subprocess
import sys
import time

PASSES = ("forward_passes", "backward_passes", "gradient_passes")


def run(otoc, doc, threads):
    t0 = time.time()
    out = subprocess.run([otoc, "sweep", "-", "--threads", str(threads)],
                         input=json.dumps(doc), capture_output=True, text=True, check=True)
    rows = [json.loads(line) for line in out.stdout.splitlines() if line]
    return rows, time.time() - t0


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    otoc, path = sys.argv[1], sys.argv[2]
    threads = int(sys.argv[sys.argv.index("--threads") + 1]) if "--threads" in sys.argv else 2
    with open(path) as f:
        doc = json.load(f)
    base = doc["base"].get("overrides", doc["base"])
    iterations = base["solver"]["iterations"]
    warm = dict(doc, warm_start="continuation")
    cold = copy.deepcopy(warm)
    cold["axes"].append({"path": "/solver/iterations", "values": [iterations]})
    (w, tw), (c, tc) = run(otoc, warm, threads), run(otoc, cold, threads)
    assert len(w) == len(c)
    pw = sum(r[k] or 0 for r in w for k in PASSES)
    pc = sum(r[k] or 0 for r in c for k in PASSES)
    conv = lambda rows: sum(r["convergence"] == "converged" for r in rows) / len(rows)
    both = [(a["J"], b["J"]) for a, b in zip(w, c)
            if a["convergence"] == "converged" and b["convergence"] == "converged"]
    rel = [abs(a - b) / max(abs(b), 1e-300) for a, b in both]
    apart = [(r["index"], r["J"], s["J"]) for r, s, x in
             zip(w, c, [abs(r["J"] - s["J"]) / abs(s["J"]) if r["J"] is not None and
                        s["J"] is not None else 0 for r, s in zip(w, c)])
             if x > 1e-7 and r["convergence"] == "converged" and s["convergence"] == "converged"]
    print(f"points {len(w)}, chains of {len(w) // len({tuple(r[a['path']] for a in doc['axes'][:-1]) for r in w})}")
    print(f"passes: continuation {pw}, cold {pc}, ratio {pw / pc:.3f}")
    print(f"wall s: continuation {tw:.1f}, cold {tc:.1f} (threads {threads})")
    print(f"converged: continuation {conv(w):.3f}, cold {conv(c):.3f}")
    print(f"both converged: {len(both)}; max relative |dJ| {max(rel) if rel else 0:.3g}; "
          f"points apart by > 1e-7: {len(apart)}")
    for i, a, b in apart[:20]:
        print(f"  point {i}: continuation J {a!r}, cold J {b!r}")


if __name__ == "__main__":
    main()
