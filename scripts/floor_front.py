#!/usr/bin/python3
"""A front of floors solved as a continuation sweep would, timed against as
many unconstrained solves.

Points n_min = linspace(lo, hi, K) on a preset's problem (lbfgsb), in order,
each solved from its predecessor's control and multipliers
(solver.initial_guess {"type": "values", "values": u, "multipliers": mu,
"penalty": rho}),
the first from the preset's own guess. The baseline is K unconstrained
lbfgsb solves of the same spec. Prints each point and the two whole-process
totals with their ratio.

usage: floor_front.py OTOC [--preset fig4a] [--points 40] [--lo 1e-6] [--hi H]
  (without --hi: the highest holdable floor, from one "n_min": "max" solve,
  less 1e-4, timed apart)
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time


def run(otoc, spec):
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(spec, f)
        path = f.name
    try:
        t = time.perf_counter()
        out = subprocess.run([otoc, "solve", path], capture_output=True, text=True)
        elapsed = time.perf_counter() - t
    finally:
        os.unlink(path)
    if out.returncode != 0:
        sys.exit("otoc solve failed: " + out.stderr.strip())
    return json.loads(out.stdout), elapsed


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("otoc")
    ap.add_argument("--preset", default="fig4a")
    ap.add_argument("--points", type=int, default=40)
    ap.add_argument("--lo", type=float, default=1e-6)
    ap.add_argument("--hi", type=float)
    ap.add_argument("--dt", type=float)
    args = ap.parse_args()

    base = json.loads(
        subprocess.run([args.otoc, "preset", args.preset], capture_output=True, text=True,
                       check=True).stdout)
    base["solver"]["method"] = "lbfgsb"
    base["solver"]["iterations"] = 2000
    base["after_horizon"] = 0
    if args.dt:
        base["solver"]["dt"] = args.dt

    hi = args.hi
    if hi is None:
        top = json.loads(json.dumps(base))
        top["constraints"] = {"n_min": "max"}
        r, t = run(args.otoc, top)
        hi = r["constraints"]["n_held"] - 1e-4
        print(f"max: n_held {r['constraints']['n_held']:.6f} in {t:.2f} s (not in the totals)")

    K = args.points
    floors = [args.lo + (hi - args.lo) * i / (K - 1) for i in range(K)]
    front_s = 0.0
    guess = None
    for a in floors:
        spec = json.loads(json.dumps(base))
        spec["constraints"] = {"n_min": a}
        if guess:
            spec["solver"]["initial_guess"] = guess
        r, t = run(args.otoc, spec)
        front_s += t
        c = r["constraints"]
        print(f"n_min {a:.6f}: {r['convergence']:>13} J {r['J']:.9f} n_held {c['n_held']:.7f} "
              f"kkt {c['kkt_residual']:.1e} rounds {c['outer_iterations']} {t:.2f} s")
        guess = {"type": "values", "values": r["trajectory"]["u"]}
        if "penalty" in c:  # a max-min result has none: its control alone
            guess.update(multipliers=c["multipliers"], penalty=c["penalty"])

    free_s = 0.0
    for _ in range(K):
        _, t = run(args.otoc, base)
        free_s += t
    print(f"front {front_s:.2f} s, {K} unconstrained {free_s:.2f} s, "
          f"ratio {front_s / free_s:.2f}; load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
