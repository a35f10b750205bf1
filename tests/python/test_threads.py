"""Solves release the GIL: other Python threads run meanwhile, and threads solve at once."""

import threading
import warnings

import pytest

import otoc


def run_side_by_side(target, names) -> None:
    threads = [threading.Thread(target=target, args=(n,)) for n in names]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=600)


def long_incentive(horizon: float) -> dict:
    """fig2a's problem over a longer horizon (horizon / 0.01 intervals), in logit
    coordinates, where each iteration takes a while and the solve runs on."""
    return otoc.validate("fig2a", overrides={"horizon": horizon, "solver": {"coordinates": "logit"}})


def test_another_python_thread_runs_while_this_one_solves():
    """A helper thread counts to 3 * 10^6 in Python while the main thread solves.

    Were the GIL held through the solve, the helper would run only in the
    moments the solving thread runs Python (the progress callback, once per
    iterate: a few switch intervals of 5 ms each time), and would need about
    ten iterates for its count (measured with the GIL held: 10^6 took 5); with
    the GIL released it needs a fraction of one (an iterate of this 10^6-interval
    solve is about 1.5 s of an idle core, the count about 0.15 s). The helper
    starts after iterate 0 and notes the iterate the solve had reached when it
    finished; the callback then stops the solve.
    """
    started, finished = threading.Event(), threading.Event()
    reached = {}
    last_k = [0]

    def helper():
        started.wait()
        at = last_k[0]
        n = 0
        while n < 3_000_000:
            n += 1
        reached["from"], reached["to"] = at, last_k[0]
        finished.set()

    class Enough(Exception):
        pass

    def progress(event):
        last_k[0] = event.k
        started.set()
        if finished.is_set():
            raise Enough

    thread = threading.Thread(target=helper)
    thread.start()
    try:
        with pytest.raises(Enough):
            otoc.solve(long_incentive(10000), progress=progress)  # 10^6 intervals
    finally:
        started.set()
        thread.join(timeout=600)
    assert finished.is_set()
    advanced = reached["to"] - reached["from"]
    assert advanced <= 2, (
        f"the helper's count took {advanced} iterates of the solve: the GIL is held while solving"
    )


def test_threads_solve_side_by_side_with_the_same_bits():
    names = ["fig4a", "fig5b", "fig2b", "fig4b"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", otoc.SolveWarning)
        alone = {n: otoc.solve(n) for n in names}
    together = {}

    def run(name):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", otoc.SolveWarning)
            together[name] = otoc.solve(name)

    run_side_by_side(run, names)
    for n in names:
        assert together[n].J.hex() == alone[n].J.hex(), n
        assert (together[n].u == alone[n].u).all()


def test_a_solve_on_a_thread_reports_to_its_own_callback():
    seen = {"fig4a": [], "fig5a": []}
    callers = {"fig4a": set(), "fig5a": set()}
    done = {}

    def run(name):
        def progress(event):
            seen[name].append(event.k)
            callers[name].add(threading.get_ident())

        done[name] = otoc.solve(name, progress=progress)
        callers[name].discard(threading.get_ident())

    run_side_by_side(run, list(seen))
    for name in seen:
        assert seen[name] == list(done[name].history["k"]) == list(range(len(seen[name])))
    assert len(seen["fig4a"]) == 21 and len(seen["fig5a"]) == 81
    assert callers == {"fig4a": set(), "fig5a": set()}  # called in the thread that solves

