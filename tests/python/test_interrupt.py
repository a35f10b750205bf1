"""Ctrl-C (SIGINT) stops a long solve and a sweep with KeyboardInterrupt.

Each runs in a child Python, which the test interrupts as a terminal would, a
moment after the child said it starts solving. No progress callback is given:
a callback runs Python code, which itself would notice the signal at the next
iterate; without one, only the solve's own watch for signals can stop it. What
is checked is that the child stops and raises; how fast is left to the
benchmarks, so the bound below (two minutes, against the half hour the solve
would need) allows for two loaded cores.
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

    print("solving", flush=True)
    try:
        {call}
    except KeyboardInterrupt:
        print("KeyboardInterrupt", flush=True)
        sys.exit(3)
    print("finished", flush=True)
    """
)

# A 10^6-interval solve: fig2a's problem over a horizon of 10,000 (dt 0.01),
# in logit coordinates; 1,000 iterations of about 1.5 s each on an idle core.
LONG_SOLVE = (
    "otoc.solve('fig2a', overrides={'horizon': 10000, "
    "'solver': {'coordinates': 'logit', 'iterations': 1000}})"
)
# Two points of 200,000 intervals and 10,000 iterations each, on two threads.
LONG_SWEEP = (
    "otoc.sweep({'base': {'preset': 'fig2a', 'overrides': {'horizon': 2000, 'solver': "
    "{'coordinates': 'logit', 'iterations': 10000}}}, "
    "'axes': [{'path': '/game/theta', 'values': [0.6, 0.7]}]}, threads=2, progress=False)"
)


def interrupt_while_solving(call: str, first_wait: float = 300, stop_wait: float = 120):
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
            first = lines.get(timeout=first_wait)  # "solving", once otoc is imported
        except queue.Empty:
            raise AssertionError(f"the child said nothing in {first_wait} s") from None
        assert first == "solving", f"the child said {first!r}: {child.stderr.read()}"
        time.sleep(2)  # into the solve's passes: its first iterate alone takes longer
        assert child.poll() is None, child.stderr.read()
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
    code, lines, err, stopped_in = interrupt_while_solving(LONG_SOLVE)
    assert code == 3 and lines == ["solving", "KeyboardInterrupt"], (code, lines, err)
    print(f"stopped {stopped_in:.2f} s after SIGINT")


def test_ctrl_c_stops_a_sweep():
    code, lines, err, stopped_in = interrupt_while_solving(LONG_SWEEP)
    assert code == 3 and lines == ["solving", "KeyboardInterrupt"], (code, lines, err)
    print(f"stopped {stopped_in:.2f} s after SIGINT")
