"""otoc.Client against a real otoc-server this module starts (OTOC_SERVER) on a
free port with a temporary SQLite store and an API token: submit, wait across a
dropped event stream, results equal bit for bit to a local otoc.solve, cancel,
paging, a sweep's table, and the service's errors with their pointers."""

import copy
import re
import socket
import threading
import time

import numpy as np
import pandas as pd
import pytest

import otoc
from conftest import Server, same_bits, without_solve_ms

TOKEN = "s3cret-token"
# Every bound below is generous: two cores shared with other work.
WAIT = 300

# A job that does not finish while a test watches it: what a test cancels, or
# cuts the stream of. fig2a's problem over 2,000 time units (200,000 intervals)
# in logit coordinates: about 0.14 s of CPU per iteration, still climbing after
# hundreds of them (a budget of 10^5 iterations is never what stops it; fig4a,
# by contrast, stalls at k = 105 within a second).
LONG = {"preset": "fig2a",
        "overrides": {"horizon": 2000, "solver": {"coordinates": "logit", "iterations": 100000}}}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("server"), "--api-token", TOKEN, "--workers", "2",
               "--max-work", "0", "--sse-keepalive", "1")
    yield s
    s.stop()


@pytest.fixture(scope="module")
def client(server):
    return otoc.Client(server.url, token=TOKEN)


class Proxy:
    """A TCP proxy in front of the server that records each request's head and
    cuts the first event stream right after the `cut_after`-th iteration event
    it forwarded: a dropped connection at a known event, not at a lucky moment."""

    def __init__(self, port: int, cut_after: int) -> None:
        self.upstream = port
        self.cut_after = cut_after
        self.heads = []
        self.cut_at_id = None  # the SSE id of the last event forwarded before the cut
        self.cut = threading.Event()
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}"
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self):
        while True:
            try:
                conn, _ = self.listener.accept()
            except OSError:
                return
            threading.Thread(target=self._serve, args=(conn,), daemon=True).start()

    def _serve(self, down):
        up = socket.create_connection(("127.0.0.1", self.upstream))
        head = b""
        while b"\r\n\r\n" not in head:
            data = down.recv(65536)
            if not data:
                down.close(), up.close()
                return
            head += data
        self.heads.append(head.split(b"\r\n\r\n", 1)[0].decode())
        up.sendall(head)
        cutting = (self.cut_after > 0 and b"/events " in head.split(b"\r\n", 1)[0]
                   and not self.cut.is_set())
        if cutting:
            self.cut.set()
        threading.Thread(target=self._pump, args=(down, up), daemon=True).start()
        if not cutting:
            self._pump(up, down)
            return
        # The body arrives chunked, one chunk per write of whole events, so the
        # events can be found in the raw bytes.
        sent, buf, seen = 0, b"", 0
        while True:
            data = up.recv(65536)
            if not data:
                break
            buf += data
            while True:
                start = buf.find(b"event: iteration\n", sent)
                end = buf.find(b"\n\n", start) if start >= 0 else -1
                if end < 0:
                    break
                seen += 1
                sent = end + 2
                if seen == self.cut_after:
                    self.cut_at_id = re.search(rb"\nid: (\d+)\n", buf[start:sent]).group(1).decode()
                    down.sendall(buf[:sent])
                    down.shutdown(socket.SHUT_RDWR)
                    down.close(), up.close()
                    return
        down.sendall(buf)
        down.close(), up.close()

    @staticmethod
    def _pump(src, dst):
        try:
            while True:
                data = src.recv(65536)
                if not data:
                    break
                dst.sendall(data)
        except OSError:
            pass
        finally:
            for s in (src, dst):
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass

    def close(self):
        self.listener.close()

    def requests(self, pattern):
        return [h for h in self.heads if re.match(pattern, h)]


class Enough(Exception):
    """Raised by a progress callback to stop waiting: the test has seen what it needs."""


def test_submit_wait_and_the_result_equal_to_a_local_solve_bit_for_bit(client):
    for name in ("fig2a", "fig4a", "fig5a"):
        job = client.submit(name)
        assert job.body["status"] in ("queued", "running", "succeeded")
        seen = []
        assert job.wait(progress=seen.append, timeout=WAIT) is otoc.JobStatus.succeeded
        local = otoc.solve(name)
        remote = job.result()
        assert isinstance(remote, otoc.Result)
        # Every iterate once, in order, as the local solve's history has them.
        assert [e.k for e in seen if isinstance(e, otoc.Iteration)] == list(local.history["k"])
        assert same_bits([remote.J, remote.theta], [local.J, local.theta]), name
        for a in ("t", "x", "n", "u", "lambda_x", "lambda_n"):
            assert same_bits(getattr(remote, a), getattr(local, a)), (name, a)
        for a in ("o", "lambda_o", "switching_function", "switching_times"):
            l, r = getattr(local, a), getattr(remote, a)
            assert (l is None and r is None) or same_bits(r, l), (name, a)
        assert remote.spec == local.spec
        # The whole document too: what `otoc solve` prints, its wall time aside.
        assert without_solve_ms(remote.to_json()) == without_solve_ms(local.to_json()), name
        assert job.status() is otoc.JobStatus.succeeded


def test_wait_resumes_with_last_event_id_after_the_stream_is_cut(server):
    proxy = Proxy(server.port, cut_after=3)
    try:
        c = otoc.Client(proxy.url, token=TOKEN)
        job = c.submit(LONG)
        seen = []

        def progress(event):
            seen.append(event)
            if isinstance(event, otoc.Iteration) and event.k == 8:
                raise Enough

        with pytest.raises(Enough):
            job.wait(progress=progress, timeout=WAIT)
        assert proxy.cut.is_set() and proxy.cut_at_id is not None, "the stream was never cut"
        streams = proxy.requests(rf"GET /api/v1/jobs/{job.id}/events ")
        assert len(streams) == 2, streams
        assert "last-event-id" not in streams[0].lower()
        # Reopened from the last event it had, so the job's ring sent the rest:
        # each iterate once, none lost (without the header it would replay from k = 0).
        assert re.search(rf"\r\nLast-Event-ID: {proxy.cut_at_id}(\r\n|$)", streams[1]), streams[1]
        assert [e.k for e in seen if isinstance(e, otoc.Iteration)] == list(range(9))
        assert job.status() is otoc.JobStatus.running, "the long job ended while watched"
        assert job.cancel() in (otoc.JobStatus.running, otoc.JobStatus.cancelled)
        assert job.wait(progress=False, timeout=WAIT) is otoc.JobStatus.cancelled
        # A job cancelled while running keeps its best control so far as its result.
        best = job.result()
        assert best.status == "cancelled" and best.iterations_done >= 8
        assert best.spec["solver"]["iterations"] == 100000 and best.spec["horizon"] == 2000
    finally:
        proxy.close()


def test_cancel_a_queued_job_and_leave_a_finished_one_be(client):
    done = client.submit("fig4a", overrides={"solver": {"iterations": 1}})
    assert done.wait(progress=False, timeout=WAIT) is otoc.JobStatus.succeeded
    assert done.cancel() is otoc.JobStatus.succeeded  # nothing to cancel: not deleted
    assert done.status() is otoc.JobStatus.succeeded
    # Both workers (and the express lane, which takes only short jobs) busy with
    # long jobs, so one more long job waits in the queue until cancelled.
    running = [client.submit(LONG) for _ in range(2)]
    queued = client.submit(LONG)
    try:
        assert queued.body["status"] == "queued"
        assert queued.cancel() is otoc.JobStatus.cancelled
        assert queued.wait(timeout=WAIT) is otoc.JobStatus.cancelled
        with pytest.raises(otoc.ServiceError) as e:
            queued.result()
        assert e.value.status == 409 and e.value.problem.get("job_status") == "cancelled"
    finally:
        for job in running:
            job.cancel()
        for job in running:
            assert job.wait(progress=False, timeout=WAIT) is otoc.JobStatus.cancelled


def test_jobs_pages_through_every_job_newest_first(server):
    proxy = Proxy(server.port, cut_after=0)
    try:
        c = otoc.Client(proxy.url, token=TOKEN)
        mine = [c.submit("fig4a", overrides={"solver": {"iterations": 1}}) for _ in range(5)]
        for job in mine:
            assert job.wait(progress=False, timeout=WAIT) is otoc.JobStatus.succeeded
        everything = [j.id for j in c.jobs(page_size=1000)]
        assert len(everything) == len(set(everything)) >= 5
        assert everything == sorted(everything, reverse=True)  # ULIDs: newest first
        before = len(proxy.requests(r"GET /api/v1/jobs\?"))
        paged = [j.id for j in c.jobs(page_size=2)]
        pages = len(proxy.requests(r"GET /api/v1/jobs\?")) - before
        assert paged == everything
        assert pages in (-(-len(everything) // 2), -(-len(everything) // 2) + 1), pages
        assert [j.id for j in c.jobs(limit=3, page_size=2)] == everything[:3]
        assert [j.id for j in c.jobs(limit=5)] == [j.id for j in reversed(mine)]
        succeeded = list(c.jobs(status="succeeded"))
        assert {j.id for j in mine} <= {j.id for j in succeeded}
        assert all(j.body["status"] == "succeeded" for j in succeeded)
        assert all(j.body["status"] in ("queued", "running")
                   for j in c.jobs(status=["queued", otoc.JobStatus.running]))
    finally:
        proxy.close()


SWEEP = {
    "base": {"preset": "fig4a", "overrides": {"solver": {"iterations": 3}}},
    "axes": [{"path": "/objective/C2", "logspace": [0.001, 1, 4]},
             {"path": "/game/theta", "linspace": [0.3, 0.9, 3]}],
}


def assert_same_rows(remote: pd.DataFrame, local: pd.DataFrame):
    assert list(remote.columns) == list(local.columns)
    for col in remote.columns:
        if col == "solve_ms":  # a wall time
            continue
        r, l = remote[col], local[col]
        if r.dtype == np.float64:
            assert same_bits(r.to_numpy(), l.to_numpy()), col
        else:
            assert r.tolist() == l.tolist(), col


def test_a_sweeps_points_as_a_dataframe_equal_to_the_local_sweep(client):
    local = otoc.sweep(SWEEP, progress=False)
    sweep = client.sweep(SWEEP)
    tables = []
    done = []

    def progress(finished, total):
        assert total == 12
        done.append(finished)
        tables.append(sweep.points())  # the table as it fills in

    assert sweep.wait(progress=progress, timeout=WAIT) is otoc.JobStatus.succeeded
    assert done and done[-1] == 12 and done == sorted(done)
    table = sweep.points()
    assert isinstance(table, pd.DataFrame) and len(table) == 12
    assert_same_rows(table, local)
    for partial in tables:  # each some of the rows, in index order
        rows = local[local["index"].isin(partial["index"])].reset_index(drop=True)
        assert list(partial["index"]) == sorted(partial["index"])
        assert_same_rows(partial.reset_index(drop=True), rows)
    assert list(sweep.points(columns=["index", "J"]).columns) == ["index", "J"]
    point = sweep.result(5)
    assert same_bits(point.J, local["J"][5]) and point.spec["game"]["theta"] == local["/game/theta"][5]


def test_cancel_a_sweep(client):
    sweep = client.sweep({"base": LONG, "axes": [{"path": "/game/theta", "values": [0.4, 0.5, 0.6]}]})
    assert sweep.cancel() is otoc.JobStatus.cancelled
    assert sweep.wait(progress=False, timeout=WAIT) is otoc.JobStatus.cancelled
    # The sweep is cancelled at once; a point that was running stops within a
    # pass of the solver, and its count moves from running to cancelled then.
    deadline = time.monotonic() + WAIT
    while (counts := sweep.info()["counts"])["running"] and time.monotonic() < deadline:
        time.sleep(0.2)
    assert counts["running"] == 0, f"a cancelled sweep's point still ran after {WAIT} s"
    assert counts["succeeded"] == 0 and counts["cancelled"] == 3, counts


# Bad documents the codec names a field of, locally and through the service alike.
BAD = [
    ({"preset": "fig4a", "overrides": {"game": {"theta": "0.5"}}}, "/game/theta"),
    ({"preset": "fig2a", "overrides": {"initial": {"x": 1.5}}}, "/initial/x"),
    ({"preset": "fig2a", "overrides": {"solvr": {}}}, "/solvr"),
    ({"preset": "fig4a", "overrides": {"objective": {"C2": 0}}}, "/objective/C2"),
    ({"preset": "fig4a", "overrides": {"solver": {"alpha": float("inf")}}}, None),
]


@pytest.mark.parametrize("doc,pointer", BAD)
def test_a_bad_spec_raises_invalid_spec_with_the_local_pointer(client, doc, pointer):
    with pytest.raises(otoc.InvalidSpec) as local:
        otoc.validate(doc)
    with pytest.raises(otoc.ServiceInvalidSpec) as remote:
        client.submit(doc)
    e = remote.value
    assert isinstance(e, otoc.InvalidSpec) and isinstance(e, otoc.ServiceError)
    assert e.pointer == local.value.pointer
    assert e.status in (400, 422) and re.fullmatch(r"urn:otoc:problem:[a-z-]+", e.type)
    assert e.title and e.detail and e.pointer in str(e) and e.instance == "/api/v1/jobs"
    if pointer is not None:
        assert e.pointer == pointer and e.message == local.value.message
    else:  # JSON cannot hold an infinity: the service's reader names where it is
        assert e.status == 400 and e.type == "urn:otoc:problem:malformed-json"
    if pointer == "/game/theta":  # a value of the wrong type: the validation problem
        assert e.status == 422 and e.type == "urn:otoc:problem:validation"
        assert e.title == "Invalid specification" and e.detail == "1 field(s) are invalid"


def test_a_bad_sweep_axis_value_is_named_by_its_pointer(client):
    doc = copy.deepcopy(SWEEP)
    doc["axes"][1] = {"path": "/game/theta", "values": [0.3, 0.5, -2]}
    with pytest.raises(otoc.ServiceInvalidSpec) as e:
        client.sweep(doc)
    assert e.value.pointer == "/axes/1/values/2" and e.value.status == 422


def test_other_errors_carry_the_problem(server, client):
    with pytest.raises(otoc.ServiceError) as e:
        otoc.Client(server.url).health()  # health needs no token
        otoc.Client(server.url).submit("fig4a")
    assert e.value.status == 401 and e.value.type == "urn:otoc:problem:unauthorized"
    assert not isinstance(e.value, otoc.InvalidSpec)
    with pytest.raises(otoc.ServiceError) as e:
        client.job("01ARZ3NDEKTSV4RRFFQ69G5FAV")
    assert e.value.status == 404 and "01ARZ3NDEKTSV4RRFFQ69G5FAV" in e.value.detail
    first = client.submit("fig4a", idempotency_key="key-1")
    assert client.submit("fig4a", idempotency_key="key-1").id == first.id
    with pytest.raises(otoc.ServiceError) as e:
        client.submit("fig4b", idempotency_key="key-1")
    assert e.value.status == 422 and e.value.problem["job_id"] == first.id
    assert not isinstance(e.value, otoc.InvalidSpec)  # it names no field
    with pytest.raises(otoc.ServiceError) as e:
        list(client.jobs(status="finished"))
    assert e.value.status == 400 and "finished" in e.value.detail


def test_wait_gives_up_at_its_timeout_saying_what_it_waited_for(client):
    job = client.submit(LONG)
    try:
        t0 = time.monotonic()
        with pytest.raises(TimeoutError, match=rf"job {job.id} had not finished after 1.5 s"):
            job.wait(progress=False, timeout=1.5)
        # The read that was waiting stops at the deadline (the bound allows a loaded machine).
        assert time.monotonic() - t0 < 60
        with pytest.raises(TimeoutError):
            job.result(timeout=0.5)
    finally:
        job.cancel()
        assert job.wait(progress=False, timeout=WAIT) is otoc.JobStatus.cancelled
