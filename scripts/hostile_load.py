#!/usr/bin/python3
"""The hostile-load benchmark's loads and probes (scripts/hostile_load.sh starts the
server and prints the table). Runs the loads one after the other, each for --phase
seconds, with GET /api/v1/health and GET /api/v1/jobs/{id} probes timed throughout (one
every ~20 ms). Prints one "row" line (tab-separated: load, probes, p50, p99, max ms,
failed) per load and "note" lines; exits 1 when a probe went unanswered or an enforced
load's p99 is not below --limit-ms."""
import argparse
import json
import os
import socket
import sys
import threading
import time

ap = argparse.ArgumentParser(description=__doc__)
ap.add_argument("--port", type=int, required=True)
ap.add_argument("--pid", type=int, required=True, help="the server's, for its RSS")
ap.add_argument("--data", required=True, help="its data directory, for the store's size")
ap.add_argument("--phase", type=float, required=True, help="seconds per load")
ap.add_argument("--streams", type=int, required=True)
ap.add_argument("--slow", type=int, required=True)
ap.add_argument("--long", type=int, required=True)
ap.add_argument("--readers", type=int, required=True)
ap.add_argument("--limit-ms", type=float, required=True)
ap.add_argument("--grid-dt", type=float, required=True, help="dt of the large result read")
ap.add_argument("--check-reads", action="store_true", help="enforce the limit on the reads too")
args = ap.parse_args()
port, pid, data = args.port, args.pid, args.data
PHASE, STREAMS, SLOW, LONG, READERS = args.phase, args.streams, args.slow, args.long, args.readers
LIMIT = args.limit_ms
GRID_DT = args.grid_dt
CHECK_READS = args.check_reads

def request(method, path, body=None, timeout=30, headers=""):
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    data = json.dumps(body).encode() if body is not None else b""
    head = f"{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n{headers}"
    if body is not None:
        head += f"Content-Type: application/json\r\nContent-Length: {len(data)}\r\n"
    s.sendall(head.encode() + b"\r\n" + data)
    chunks = []
    while True:
        c = s.recv(1 << 16)
        if not c:
            break
        chunks.append(c)
    s.close()
    raw = b"".join(chunks)
    status = int(raw.split(b" ", 2)[1]) if raw else 0
    return status, raw.split(b"\r\n\r\n", 1)[1] if b"\r\n\r\n" in raw else b""

def submit(spec):
    status, body = request("POST", "/api/v1/jobs", spec)
    assert status == 202, (status, body)
    return json.loads(body)["id"]

def wait_status(job, want, timeout=120):
    end = time.time() + timeout
    while time.time() < end:
        st = json.loads(request("GET", f"/api/v1/jobs/{job}")[1])
        if st["status"] in want:
            return st
        time.sleep(0.05)
    raise SystemExit(f"job {job} never reached {want}")

def rss_mb():
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")

# Probes: one keep-alive connection, health and a job's status in turn.
class Prober:
    def __init__(self, job):
        self.job, self.samples, self.failures, self.stop = job, [], 0, False
    def run(self):
        conn = None
        i = 0
        while not self.stop:
            path = "/api/v1/health" if i % 2 == 0 else f"/api/v1/jobs/{self.job}"
            i += 1
            t0 = time.perf_counter()
            try:
                if conn is None:
                    conn = socket.create_connection(("127.0.0.1", port), timeout=10)
                conn.sendall(f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n".encode())
                buf = b""
                while b"\r\n\r\n" not in buf:
                    c = conn.recv(65536)
                    if not c:
                        raise OSError("closed")
                    buf += c
                head, rest = buf.split(b"\r\n\r\n", 1)
                length = int([l for l in head.split(b"\r\n") if l.lower().startswith(b"content-length:")][0].split(b":")[1])
                while len(rest) < length:
                    rest += conn.recv(65536)
                if not head.startswith(b"HTTP/1.1 200"):
                    self.failures += 1
                self.samples.append((time.perf_counter() - t0) * 1000)
            except OSError:
                self.failures += 1
                conn = None
            time.sleep(0.02)

def percentile(xs, p):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(p * len(xs)))] if xs else float("nan")

results = []
def measure(name, job, load_start, load_stop, enforced=True):
    state = load_start()
    prober = Prober(job)
    t = threading.Thread(target=prober.run)
    t.start()
    time.sleep(PHASE)
    prober.stop = True
    t.join()
    load_stop(state)
    s = prober.samples
    results.append((name, len(s), percentile(s, 0.5), percentile(s, 0.99), max(s) if s else float("nan"), prober.failures, enforced))

none = lambda: None

# Runs for hours by construction: 30,000 iterations on 300,000 intervals, and alpha 1e-300
# accepts any step that does not lower J, so the line search never gives up early.
LONG_SPEC = {"preset": "fig2a", "overrides": {"horizon": 3000, "solver": {"iterations": 30000, "dt": 0.01, "alpha": 1e-300}}}
# A job that runs the whole time: the streams' subject and the status probed.
runner = submit(LONG_SPEC)
wait_status(runner, {"running"})
# A finished job with a large result for the readers.
big = submit({"preset": "fig2a", "overrides": {"horizon": 3000, "solver": {"iterations": 2, "dt": GRID_DT}}})
wait_status(big, {"succeeded"}, timeout=600)
big_bytes = len(request("GET", f"/api/v1/jobs/{big}/result")[1])
rss_before = rss_mb()

measure("idle", runner, none, lambda s: None)

def open_streams():
    socks = []
    for _ in range(STREAMS):
        s = socket.create_connection(("127.0.0.1", port), timeout=10)
        s.sendall(f"GET /api/v1/jobs/{runner}/events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n".encode())
        socks.append(s)
    opened = sum(1 for s in socks if s.recv(4096).startswith(b"HTTP/1.1 200"))
    if opened != STREAMS:
        print(f"only {opened} of {STREAMS} streams opened", file=sys.stderr)
    # Keep reading so the server never blocks on a full socket.
    stop = threading.Event()
    def drain():
        while not stop.is_set():
            for s in socks:
                try:
                    s.setblocking(False)
                    s.recv(1 << 16)
                except OSError:
                    pass
            time.sleep(0.05)
    t = threading.Thread(target=drain)
    t.start()
    return socks, stop, t
def close_sockets(state):  # (sockets, their thread's stop event, the thread)
    socks, stop, t = state
    stop.set()
    t.join()
    for s in socks:
        s.close()
measure(f"{STREAMS} event streams", runner, open_streams, close_sockets)

def open_slow():
    socks = []
    for _ in range(SLOW):
        s = socket.create_connection(("127.0.0.1", port), timeout=10)
        s.sendall(b"GET /api/v1/health HTTP/1.1\r\n")
        socks.append(s)
    stop = threading.Event()
    def trickle():
        while not stop.wait(4):
            for s in socks:
                try:
                    s.sendall(b"X")
                except OSError:
                    pass
    t = threading.Thread(target=trickle)
    t.start()
    return socks, stop, t
measure(f"{SLOW} slow connections (1 byte / 4 s)", runner, open_slow, close_sockets)

long_jobs = []
def start_long():
    for _ in range(LONG):
        long_jobs.append(submit(LONG_SPEC))
measure(f"{LONG} long jobs queued", runner, start_long, lambda s: None)
for j in long_jobs:
    request("DELETE", f"/api/v1/jobs/{j}")

def start_reads():
    stop = threading.Event()
    def read():
        while not stop.is_set():
            request("GET", f"/api/v1/jobs/{big}/result", headers="Accept-Encoding: gzip\r\n", timeout=120)
    ts = [threading.Thread(target=read) for _ in range(READERS)]
    for t in ts:
        t.start()
    return stop, ts
def stop_reads(state):
    stop, ts = state
    stop.set()
    for t in ts:
        t.join()
measure(f"{READERS} concurrent reads of a {big_bytes / 1e6:.1f} MB result", runner, start_reads, stop_reads,
        enforced=bool(CHECK_READS))

request("DELETE", f"/api/v1/jobs/{runner}")
time.sleep(0.5)
rss_after = rss_mb()
db = sum(os.path.getsize(os.path.join(data, f)) for f in os.listdir(data) if f.startswith("otoc.db"))
jobs = len(json.loads(request("GET", "/api/v1/jobs?limit=1000")[1])["jobs"])

bad = False
for name, n, p50, p99, mx, failed, enforced in results:
    note = "" if enforced else " (not checked)"
    print(f"row\t{name}{note}\t{n}\t{p50:.2f}\t{p99:.2f}\t{mx:.2f}\t{failed}")
    bad |= failed > 0 or (enforced and not (p99 < LIMIT))
print(f"note\tRSS before the loads {rss_before:.0f} MB, after {rss_after:.0f} MB")
print(f"note\tstore: {db / 1e6:.1f} MB for {jobs} jobs = {db / max(jobs, 1) / 1e3:.0f} kB per job")
if bad:
    print(f"hostile_load: FAILED (a probe went unanswered or a p99 is above {LIMIT} ms)", file=sys.stderr)
    sys.exit(1)
