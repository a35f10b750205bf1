"""Ctrl-C (SIGINT) stops a long solve and a sweep with KeyboardInterrupt.

Each runs in a child Python, which the test interrupts as a terminal would,
once the child has shown that it is solving. What is checked is that the
child stops and raises; how fast is left to the benchmarks, so the waits
below are generous bounds for two loaded cores.
"""

import os
import queue
import signal
import subprocess
import sys
import textwrap
import threading
import time

CHILD = textwrap.dedent(
    """
    import signal, sys, time
    # A child started from a shell without job control inherits SIGINT
    # ignored, and Python then installs no handler: ask for the default one.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    import otoc

    def progress(*event):
        print("progress", *event, flush=True)

    try:
        {call}
    except KeyboardInterrupt:
        print("KeyboardInterrupt", flush=True)
        sys.exit(3)
    print("finished", flush=True)
    """
)

# A 10^6-interval solve: fig2a's problem over a horizon of 10,000 (dt 0.01),
# in logit coordinates; 40 iterations of about 1.5 s each on an idle core.
LONG_SOLVE = (
    "otoc.solve('fig2a', progress=progress, overrides={'horizon': 10000, "
    "'solver': {'coordinates': 'logit'}})"
)
# A short point (it reports progress), then two of 200,000 intervals and 200
# iterations (about a minute each), one at a time.
LONG_SWEEP = (
    "otoc.sweep({'base': {'preset': 'fig2a', 'overrides': {'solver': "
    "{'coordinates': 'logit', 'iterations': 200}}}, "
    "'axes': [{'path': '/horizon', 'values': [1, 2000, 2000]}]}, threads=1, progress=progress)"
)


def interrupt_after_first_progress(call: str, first_wait: float = 300, stop_wait: float = 120):
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD.format(call=call)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines: "queue.Queue[str]" = queue.Queue()
    reader = threading.Thread(target=lambda: [lines.put(l.rstrip("\n")) for l in child.stdout])
    reader.start()
    try:
        try:
            first = lines.get(timeout=first_wait)  # the first iterate, or the child's end
        except queue.Empty:
            raise AssertionError(f"no progress from the child in {first_wait} s") from None
        assert first.startswith("progress"), f"the child said {first!r}: {child.stderr.read()}"
        t_signal = time.monotonic()
        os.kill(child.pid, signal.SIGINT)
        try:
            child.wait(timeout=stop_wait)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"the child ran on {stop_wait} s after SIGINT") from None
        stopped_in = time.monotonic() - t_signal
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        reader.join()
    err = child.stderr.read()
    child.stderr.close()
    return child.returncode, [first, *iter_queue(lines)], err, stopped_in


def iter_queue(q):
    while not q.empty():
        yield q.get()


def test_ctrl_c_stops_a_long_solve():
    code, lines, err, stopped_in = interrupt_after_first_progress(LONG_SOLVE)
    assert code == 3 and lines[-1] == "KeyboardInterrupt", (code, lines[-3:], err)
    iterates = [l for l in lines if l.startswith("progress")]
    # Stopped well before its 41 iterates (it would run on for about a minute).
    assert len(iterates) < 41, f"{len(iterates)} iterates: the solve ran to its end"
    print(f"stopped {stopped_in:.2f} s after SIGINT, after {len(iterates)} iterates")


def test_ctrl_c_stops_a_sweep():
    code, lines, err, stopped_in = interrupt_after_first_progress(LONG_SWEEP)
    assert code == 3 and lines[-1] == "KeyboardInterrupt", (code, lines[-3:], err)
    assert "finished" not in lines
    print(f"stopped {stopped_in:.2f} s after SIGINT")
