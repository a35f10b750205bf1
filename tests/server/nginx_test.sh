#!/usr/bin/env bash
# docker/nginx.conf in front of a real otoc-server on loopback: requests
# pass, a slow header is cut off at client_header_timeout while health stays
# fast, event streams beyond the per-client limit get 503, a chunked upload
# reaches otoc with a length, a GET whose body is a request creates no job. Exit 77 (skipped) without nginx.
# Usage: tests/server/nginx_test.sh path/to/otoc-server
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
server=$1
command -v nginx >/dev/null || { echo "nginx not installed: skipped"; exit 77; }

work=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT

"$server" --host 127.0.0.1 --port 0 --data-dir "$work/data" --static-dir "$work" --workers 1 \
  --log-level warn --shutdown-grace 0 --allowed-hosts localhost >"$work/stdout" 2>"$work/otoc.log" &
pids+=($!)
for _ in $(seq 200); do grep -q listening "$work/stdout" 2>/dev/null && break; sleep 0.05; done
otoc_port=$(sed -n 's|.*http://127.0.0.1:\([0-9]*\).*|\1|p' "$work/stdout")
[[ -n $otoc_port ]] || { cat "$work/otoc.log"; exit 1; }
edge_port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')

# The shipped file, with this run's ports and a 2 s header timeout (10 s as shipped).
mkdir -p "$work/nginx/tmp"
sed -e "s/127.0.0.1:8080/127.0.0.1:$otoc_port/" -e "s/127.0.0.1:8081/127.0.0.1:$edge_port/" \
  -e "s/client_header_timeout 10s/client_header_timeout 2s/" \
  "$here/docker/nginx.conf" >"$work/nginx/nginx.conf"
grep -q "client_header_timeout 2s" "$work/nginx/nginx.conf"
nginx -p "$work/nginx" -c "$work/nginx/nginx.conf" -e stderr -g "daemon off;" 2>"$work/nginx.log" &
pids+=($!)
for _ in $(seq 200); do
  python3 -c "import socket; socket.create_connection(('127.0.0.1', $edge_port), 0.2)" 2>/dev/null && break
  sleep 0.05
done

python3 - "$edge_port" <<'PY'
import json, socket, sys, threading, time
port = int(sys.argv[1])

def raw(data, timeout=10):
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    s.sendall(data)
    out = b""
    while True:
        try:
            c = s.recv(65536)
        except socket.timeout:
            break
        if not c:
            break
        out += c
    s.close()
    return out

def get(path, host="localhost"):
    t0 = time.perf_counter()
    r = raw(f"GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n".encode())
    return int(r.split(b" ")[1]), r.split(b"\r\n\r\n", 1)[1], (time.perf_counter() - t0) * 1000

status, body, _ = get("/api/v1/health")
assert status == 200 and json.loads(body)["status"] == "ok", (status, body)
status, _, _ = get("/api/v1/health", host="attacker.example")
assert status == 400, status  # otoc's Host check sees the client's Host through nginx

# A chunked upload: nginx buffers it and sends otoc a Content-Length.
# Runs for minutes (see long_spec in support.cpp), so its streams stay open.
spec = json.dumps({"preset": "fig2a", "overrides": {"horizon": 3000, "solver": {"iterations": 30000, "dt": 0.01, "alpha": 1e-300}}}).encode()
chunked = b"%x\r\n%s\r\n0\r\n\r\n" % (len(spec), spec)
r = raw(b"POST /api/v1/jobs HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n" + chunked)
assert r.startswith(b"HTTP/1.1 202"), r[:200]
job = json.loads(r.split(b"\r\n\r\n", 1)[1])["id"]

# Request smuggling (CL.0): a GET whose body is a POST. nginx passes the
# body on to otoc; otoc must not read it as the next request on the
# upstream connection (5 tries, each on a fresh client connection).
def job_count():
    return len(json.loads(get("/api/v1/jobs?limit=100")[1])["jobs"])
before = job_count()
post = json.dumps({"preset": "fig4a", "overrides": {"solver": {"iterations": 2}}}).encode()
inner = (b"POST /api/v1/jobs HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\n"
         b"Content-Length: %d\r\n\r\n%s" % (len(post), post))
statuses = []
for _ in range(5):
    r = raw(b"GET /api/v1/health HTTP/1.1\r\nHost: localhost\r\nContent-Length: %d\r\n\r\n%s" % (len(inner), inner)
            + b"GET /api/v1/health HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n", timeout=3)
    statuses.append(int(r.split(b" ")[1]))
time.sleep(0.5)
after = job_count()
print(f"GET with a POST as its body through nginx: answers {statuses}, jobs {before} -> {after}")
assert after == before, (before, after)
assert all(s == 400 for s in statuses), statuses

# A slow header: cut off by nginx after client_header_timeout (2 s here),
# while health stays fast.
slow = []
for _ in range(100):
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(b"GET /api/v1/health HTTP/1.1\r\n")
    slow.append(s)
t0 = time.time()
lat = []
while time.time() - t0 < 1.5:
    for s in slow:
        try:
            s.sendall(b"X")
        except OSError:
            pass
    lat.append(get("/api/v1/health")[2])
    time.sleep(0.05)
lat.sort()
p99 = lat[min(len(lat) - 1, int(0.99 * len(lat)))]
print(f"health through nginx with 100 slow headers: p99 {p99:.1f} ms over {len(lat)} probes")
# A bound on starvation (without the proxy's timeouts every probe waited 10 s);
# the latency figures are scripts/hostile_load.sh's, not a timed test's.
assert p99 < 1000, p99
closed = 0
for s in slow:
    s.settimeout(4)
    try:
        while s.recv(4096):
            pass
        closed += 1
    except OSError:
        pass
print(f"{closed} of 100 slow headers cut off by nginx")
assert closed == 100, closed

# Event streams: 16 per client, the 17th gets 503.
streams = []
for i in range(16):
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(f"GET /api/v1/jobs/{job}/events HTTP/1.1\r\nHost: localhost\r\n\r\n".encode())
    head = s.recv(4096)
    assert head.startswith(b"HTTP/1.1 200"), head[:200]
    streams.append(s)
status, _, _ = get(f"/api/v1/jobs/{job}/events")
assert status == 503, (status, get(f"/api/v1/jobs/{job}")[1][:300])
status, _, _ = get(f"/api/v1/jobs/{job}")
assert status == 200, status  # polls are not streams
for s in streams:
    s.close()
raw(f"DELETE /api/v1/jobs/{job} HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n".encode())
print("nginx in front of otoc-server: ok")
PY
