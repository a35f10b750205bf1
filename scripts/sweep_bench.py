#!/usr/bin/python3
"""The figures of scripts/sweep_bench.sh's 1,000-point sweep, one "figure<TAB>value" line
each: throughput against workers x the single-solve rate (the mean of the points' own
solve_ms), the service's overhead per point, its CPU beside the CLI's for the same points,
and (with --db) the stored bytes per point."""
import argparse
import json
import sqlite3
from datetime import datetime

ap = argparse.ArgumentParser(description=__doc__)
ap.add_argument("--table", required=True, help="GET .../points?columns=solve_ms")
ap.add_argument("--status", required=True, help="GET /sweeps/{id}")
ap.add_argument("--wall", type=float, required=True, help="submit to done, s")
ap.add_argument("--workers", type=int, required=True)
ap.add_argument("--server-cpu", type=float, required=True, help="the server's CPU s meanwhile")
ap.add_argument("--cli-cpu", type=float, required=True, help="otoc sweep --threads 1's CPU s")
ap.add_argument("--db", help="the server's SQLite file, for the stored bytes")
args = ap.parse_args()

ms = json.load(open(args.table))["columns"]["solve_ms"]
st = json.load(open(args.status))
n, wall, workers = len(ms), args.wall, args.workers
mean = sum(ms) / n / 1000
rate, ideal = n / wall, workers / mean
t = lambda k: datetime.fromisoformat(st[k].replace("Z", "+00:00")).timestamp()
run = t("finished_at") - t("started_at")
rows = [
    (f"{n}-point sweep, submit to done", f"{wall:.2f} s = {rate:.1f} points/s"),
    ("single solve (mean solve_ms)", f"{mean * 1000:.2f} ms: workers x rate = {ideal:.1f} points/s"),
    ("throughput / (workers x single-solve rate)", f"{rate / ideal:.3f}"),
    ("overhead per point (wall x workers / points - mean solve)", f"{(wall * workers / n - mean) * 1000:.2f} ms"),
    ("running (started_at to finished_at)", f"{run:.2f} s: ratio {n / run / ideal:.3f}, overhead per point {(run * workers / n - mean) * 1000:.2f} ms"),
    ("CPU: server / otoc sweep --threads 1", f"{args.server_cpu:.2f} s / {args.cli_cpu:.2f} s: service CPU per point {(args.server_cpu - args.cli_cpu) / n * 1000:.2f} ms"),
]
if args.db:
    db = sqlite3.connect(f"file:{args.db}?mode=ro", uri=True)
    count, size = db.execute(
        "SELECT count(*), sum(length(row) + length(status) + length(sweep_id) + 8)"
        " FROM sweep_points WHERE sweep_id = ?", (st["id"],)).fetchone()
    rows.append(("stored bytes per point (row text and key)", f"{size / count:.0f}"))
for figure, value in rows:
    print(f"{figure}\t{value}")
