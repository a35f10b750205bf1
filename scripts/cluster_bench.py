#!/usr/bin/python3
"""The client and the arithmetic of scripts/cluster_bench.sh:
  claims PORT N OUT      N jobs one at a time, each waited for, so that a worker is always
                         idle on LISTEN; "ID ACKED" lines (the 202's receipt, epoch s) to OUT
  latency ACKED RUNS     claim latency from OUT and RUNS (psql -A: job_id|started|created_ms):
                         "figure<TAB>value" lines
  run-jobs PORT N        N fig4a jobs submitted, then waited for; prints the wall seconds
  cpu PID...             the CPU seconds those processes used so far
  pg-cpu POSTMASTER      PostgreSQL's: the postmaster, its reaped children and live ones"""
import json
import os
import sys
import time
import urllib.request

HZ = os.sysconf("SC_CLK_TCK")


def post(port, body):
    req = urllib.request.Request(f"http://127.0.0.1:{port}/api/v1/jobs", data=json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req) as r:
        return json.load(r)["id"]


def get(port, path):
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/v1{path}") as r:
        return json.load(r)


def stat(pid):  # the fields after the command's name: [0] state, [1] ppid, [11] utime ...
    with open(f"/proc/{pid}/stat") as f:
        return f.read().rsplit(")", 1)[1].split()


def percentile(xs, p):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(p * len(xs)))]


def claims(port, n, out):
    with open(out, "w") as f:
        for _ in range(n):
            job = post(port, {"preset": "fig4a", "overrides": {"solver": {"iterations": 1}}})
            f.write(f"{job} {time.time():.6f}\n")
            while get(port, f"/jobs/{job}")["status"] not in ("succeeded", "failed"):
                time.sleep(0.005)
            time.sleep(0.02)


def latency(acked_file, runs_file):
    # "start - 202" slightly understates commit -> start, by the answer's trip;
    # "start - created" overstates it by the commit itself.
    acked = dict(line.split() for line in open(acked_file))
    after_ack, after_created = [], []
    for line in open(runs_file):
        job, started, created_ms = line.strip().split("|")
        if job in acked:
            after_ack.append((float(started) - float(acked[job])) * 1000)
            after_created.append(float(started) * 1000 - float(created_ms))
    for name, xs in (("start - 202", after_ack), ("start - created", after_created)):
        print(f"claim latency, {name}, {len(xs)} jobs\tmedian {percentile(xs, 0.5):.1f} ms, "
              f"p99 {percentile(xs, 0.99):.1f} ms, max {max(xs):.1f} ms")


def run_jobs(port, n):
    t0 = time.time()
    for _ in range(n):
        post(port, {"preset": "fig4a"})
    # Done when no job is queued or running: one short indexed read per 50 ms (listing
    # every job each time cost the database more than the jobs did).
    while get(port, "/jobs?status=queued,running&limit=1")["jobs"]:
        time.sleep(0.05)
    print(f"{time.time() - t0:.2f}")


def cpu(pids):
    print(sum(int(s[11]) + int(s[12]) for s in map(stat, pids)) / HZ)


def pg_cpu(pm):
    t = sum(int(x) for x in stat(pm)[11:15])
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            s = stat(pid)
        except OSError:
            continue
        if s[1] == pm:
            t += int(s[11]) + int(s[12])
    print(t / HZ)


cmd, args = sys.argv[1], sys.argv[2:]
if cmd == "claims":
    claims(int(args[0]), int(args[1]), args[2])
elif cmd == "latency":
    latency(*args)
elif cmd == "run-jobs":
    run_jobs(int(args[0]), int(args[1]))
elif cmd == "cpu":
    cpu(args)
elif cmd == "pg-cpu":
    pg_cpu(args[0])
else:
    sys.exit(__doc__)
