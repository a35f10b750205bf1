"""The Python package against the CLI, side by side in one run (not a test).

    .venv/bin/python python/bench.py [--cli build/bin/otoc] [--pairs 9]

1. otoc.solve("fig4a") against `otoc solve` on the same spec: the core's
   solve_ms of each, and the Python call's whole wall time (target: within 5%).
2. A 1,000-point otoc.sweep against `otoc sweep --format csv`, the whole
   process (target: within 5% of its wall time).
3. Two Python threads solving fig2a and fig5a at once against one thread
   solving both in turn (target: at most 0.6x).

Runs are paired, A B A B, so that both sides see the same load; each line
gives the medians and the median of the per-pair ratios, and the load
average (1, 5, 15 min) before and after.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import warnings

# The installed package, not python/otoc beside this file (which has no extension).
sys.path = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]
import otoc  # noqa: E402


def load() -> str:
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def paired(a, b, pairs: int):
    """Medians of a() and b() and the median of the ratios b/a, over pairs run a b a b."""
    ta, tb, ratios = [], [], []
    for _ in range(pairs):
        x, y = a(), b()
        ta.append(x)
        tb.append(y)
        ratios.append(y / x)
    return statistics.median(ta), statistics.median(tb), statistics.median(ratios)


def line(what, name_a, a, name_b, b, ratio, target, ok, before):
    verdict = "met" if ok else "MISSED"
    print(
        f"{what}: {name_a} {a:.1f} ms, {name_b} {b:.1f} ms, ratio {ratio:.3f} "
        f"(target {target}: {verdict}); load {before} -> {load()}"
    )


def bench_solve(cli: str, pairs: int) -> None:
    spec = json.dumps(otoc.preset("fig4a"))
    otoc.solve("fig4a")  # the first call imports pandas
    walls = []

    def cli_ms():
        out = subprocess.run([cli, "solve", "-"], input=spec, capture_output=True, text=True, check=True)
        return json.loads(out.stdout)["stats"]["solve_ms"]

    def python_ms():
        t0 = time.perf_counter()
        r = otoc.solve("fig4a")
        walls.append(1000 * (time.perf_counter() - t0))
        return r.stats.solve_ms

    before = load()
    a, b, ratio = paired(cli_ms, python_ms, pairs)
    line("fig4a solve_ms", "otoc solve", a, "otoc.solve", b, ratio, "<= 1.05", ratio <= 1.05, before)
    wall = statistics.median(walls)
    print(f"  otoc.solve's whole call: median {wall:.1f} ms ({wall / a:.3f}x the CLI's solve_ms)")


def bench_sweep(cli: str, pairs: int) -> None:
    # 1,000 short points: fig4a's problem over 10 time units.
    doc = {
        "base": {"preset": "fig4a", "overrides": {"horizon": 10, "after_horizon": 0}},
        "axes": [
            {"path": "/objective/C2", "logspace": [0.01, 1, 10]},
            {"path": "/game/A0/0", "linspace": [4, 7, 10]},
            {"path": "/game/theta", "linspace": [0.3, 0.8, 10]},
        ],
    }
    with tempfile.NamedTemporaryFile("w", suffix=".json") as f:
        json.dump(doc, f)
        f.flush()

        def cli_ms():
            t0 = time.perf_counter()
            subprocess.run([cli, "sweep", f.name, "--format", "csv"], stdout=subprocess.DEVNULL, check=True)
            return 1000 * (time.perf_counter() - t0)

        def python_ms():
            t0 = time.perf_counter()
            df = otoc.sweep(doc, progress=False)
            assert len(df) == 1000
            return 1000 * (time.perf_counter() - t0)

        before = load()
        a, b, ratio = paired(cli_ms, python_ms, pairs)
    line("1,000-point sweep", "otoc sweep", a, "otoc.sweep", b, ratio, "<= 1.05", ratio <= 1.05, before)


def bench_threads(pairs: int) -> None:
    names = ("fig2a", "fig5a")
    for n in names:
        otoc.solve(n)

    cpu = {"in turn": [], "side by side": []}
    cores = {"in turn": [], "side by side": []}

    def in_turn():
        c0, t0 = os.times(), time.perf_counter()
        for n in names:
            otoc.solve(n)
        wall, c1 = time.perf_counter() - t0, os.times()
        used = c1.user - c0.user + c1.system - c0.system
        cpu["in turn"].append(used)
        cores["in turn"].append(used / wall)
        return 1000 * wall

    def side_by_side():
        threads = [threading.Thread(target=otoc.solve, args=(n,)) for n in names]
        c0, t0 = os.times(), time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        wall, c1 = time.perf_counter() - t0, os.times()
        used = c1.user - c0.user + c1.system - c0.system
        cpu["side by side"].append(used)
        cores["side by side"].append(used / wall)
        return 1000 * wall

    before = load()
    a, b, ratio = paired(in_turn, side_by_side, pairs)
    line("fig2a + fig5a", "one thread in turn", a, "two threads", b, ratio, "<= 0.6", ratio <= 0.6, before)
    # CPU seconds per wall second: about 2 for the two threads when both had a core,
    # 1 for one thread in turn. Where other processes hold the cores (a load above 2,
    # or a CPU share of this process's group), the two threads get no more than one
    # thread did, and the ratio above then measures the machine, not the package.
    side, turn = statistics.median(cpu["side by side"]), statistics.median(cpu["in turn"])
    print(
        f"  cores used (median): {statistics.median(cores['side by side']):.2f} by the two "
        f"threads, {statistics.median(cores['in turn']):.2f} by one thread in turn; CPU time "
        f"{1000 * side:.0f} ms side by side against {1000 * turn:.0f} ms in turn ({side / turn:.3f}x)"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cli", default="build/bin/otoc", help="the otoc executable")
    p.add_argument("--pairs", type=int, default=9, help="pairs of runs per comparison")
    p.add_argument("--only", choices=["solve", "sweep", "threads"], help="one comparison")
    args = p.parse_args()
    warnings.simplefilter("ignore", otoc.SolveWarning)
    print(f"otoc {otoc.__version__} from {otoc.__file__}, {args.pairs} pairs each")
    if args.only in (None, "solve"):
        bench_solve(args.cli, args.pairs)
    if args.only in (None, "sweep"):
        bench_sweep(args.cli, max(3, args.pairs // 3))
    if args.only in (None, "threads"):
        bench_threads(args.pairs)


if __name__ == "__main__":
    main()
