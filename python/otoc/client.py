"""A client of otoc-server (server/README.md): jobs and sweeps over HTTP.

Standard library only (http.client). A job's result is the same
:class:`~otoc.Result` a local solve gives, read from the service's JSON;
errors are the service's problem+json, raised as :class:`~otoc.ServiceError`
(:class:`~otoc.ServiceInvalidSpec`, also an :class:`~otoc.InvalidSpec`, when
it names fields). ::

    c = otoc.Client("http://127.0.0.1:8080", token=None)
    job = c.submit("fig4a", overrides={"solver": {"iterations": 30}})
    job.wait()                       # follows the job's events, with a progress bar
    r = job.result()                 # otoc.Result, bit for bit a local otoc.solve's
    s = c.sweep({"base": {"preset": "fig4a"},
                 "axes": [{"path": "/objective/C2", "logspace": [0.001, 1, 7]}]})
    s.points()                       # the points finished so far (a DataFrame)
"""

from __future__ import annotations

import gzip
import http.client
import json
import socket
import time
import urllib.parse
import warnings as _warnings
from typing import Any, Callable, Dict, Iterable, Iterator, List, Mapping, Optional, Tuple, Union

from ._errors import ServiceError, SolveWarning, service_error
from ._progress import SolveProgress, SweepProgress
from ._result import Result, _Name

__all__ = ["Client", "Job", "JobStatus", "Sweep"]

Spec = Union[str, Mapping[str, Any]]
Progress = Union[None, bool, Callable[..., Any]]


class JobStatus(_Name):
    """Where a job or a sweep is: the service's five names (it compares equal to them)."""

    queued = "queued"
    running = "running"
    succeeded = "succeeded"
    failed = "failed"
    cancelled = "cancelled"

    @property
    def finished(self) -> bool:
        return self in (JobStatus.succeeded, JobStatus.failed, JobStatus.cancelled)


# How long a read of an event stream may wait: the server sends a comment after
# --sse-keepalive (5 s by default) without an event, so a stream silent this
# long is a dead connection, read again from where it stopped.
_STREAM_READ_TIMEOUT = 60.0
# Consecutive failed attempts to reopen a stream before wait() gives up.
_RECONNECT_ATTEMPTS = 10


def _statuses(status: Union[None, str, JobStatus, Iterable[Union[str, JobStatus]]]) -> Optional[str]:
    if status is None:
        return None
    if isinstance(status, str):
        return str(status)
    return ",".join(str(s) for s in status)


class _Http:
    """One request per connection (the service answers keep-alive, but a fresh
    connection costs little on a LAN and shares nothing between threads)."""

    def __init__(self, url: str, token: Optional[str], timeout: float) -> None:
        parts = urllib.parse.urlsplit(url)
        if parts.scheme not in ("http", "https") or not parts.hostname:
            raise ValueError(f"the service's URL must be http:// or https://HOST[:PORT]; got {url!r}")
        self.https = parts.scheme == "https"
        self.host = parts.hostname
        self.port = parts.port
        path = parts.path.rstrip("/")
        # The server's root or its API's: both name the same service.
        self.base = path if path.endswith("/api/v1") else path + "/api/v1"
        self.url = f"{parts.scheme}://{parts.netloc}{self.base}"
        self.token = token
        self.timeout = timeout

    def connect(self, timeout: float) -> http.client.HTTPConnection:
        cls = http.client.HTTPSConnection if self.https else http.client.HTTPConnection
        return cls(self.host, self.port, timeout=timeout)

    def headers(self, extra: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
        h = {"Accept": "application/json", "User-Agent": "otoc-python"}
        if self.token is not None:
            h["Authorization"] = f"Bearer {self.token}"
        if extra:
            h.update(extra)
        return h

    def target(self, path: str, query: Optional[Mapping[str, Any]] = None) -> str:
        q = {k: v for k, v in (query or {}).items() if v is not None}
        return self.base + path + ("?" + urllib.parse.urlencode(q) if q else "")

    def request(
        self,
        method: str,
        path: str,
        *,
        body: Optional[str] = None,
        query: Optional[Mapping[str, Any]] = None,
        headers: Optional[Mapping[str, str]] = None,
    ) -> Tuple[int, http.client.HTTPMessage, bytes]:
        """The answer's status, headers and (decompressed) body; a problem raises."""
        h = self.headers(headers)
        h["Accept-Encoding"] = "gzip"
        data = None
        if body is not None:
            data = body.encode("utf-8")
            h["Content-Type"] = "application/json"
        conn = self.connect(self.timeout)
        try:
            conn.request(method, self.target(path, query), body=data, headers=h)
            resp = conn.getresponse()
            raw = resp.read()
        finally:
            conn.close()
        if resp.getheader("Content-Encoding", "") == "gzip":
            raw = gzip.decompress(raw)
        if resp.status >= 400:
            raise _problem(resp, raw)
        return resp.status, resp.headers, raw

    def json(self, method: str, path: str, **kw: Any) -> Any:
        status, _, raw = self.request(method, path, **kw)
        return json.loads(raw) if raw else None

    def stream(
        self, path: str, last_event_id: Optional[str], timeout: float
    ) -> Tuple[http.client.HTTPConnection, http.client.HTTPResponse]:
        """An open event stream (its connection, to be closed by the caller)."""
        h = self.headers({"Accept": "text/event-stream", "Cache-Control": "no-cache"})
        if last_event_id is not None:
            h["Last-Event-ID"] = last_event_id
        conn = self.connect(timeout)
        try:
            conn.request("GET", self.target(path), headers=h)
            resp = conn.getresponse()
            if resp.status >= 400:
                raise _problem(resp, resp.read())
        except BaseException:
            conn.close()
            raise
        return conn, resp


def _problem(resp: http.client.HTTPResponse, raw: bytes) -> ServiceError:
    try:
        body = json.loads(raw) if raw else {}
    except ValueError:
        body = None
    if not isinstance(body, dict):  # not a problem document (a proxy's page, say)
        text = raw.decode("utf-8", "replace").strip()
        body = {"title": resp.reason, "status": resp.status, "detail": text[:500]}
    retry = resp.getheader("Retry-After")
    try:
        retry_after = float(retry) if retry is not None else None
    except ValueError:
        retry_after = None
    return service_error(resp.status, body, retry_after)


def _events(resp: http.client.HTTPResponse) -> Iterator[Tuple[str, Optional[str], str]]:
    """The Server-Sent Events of a stream as (event, id, data), until it ends. An
    event cut off by a dropped connection is not yielded (SSE dispatches on the
    blank line that ends an event)."""
    event: str = ""
    eid: Optional[str] = None
    data: List[str] = []
    while True:
        line = resp.readline()
        if not line:
            return
        text = line.decode("utf-8")
        if text.endswith("\n"):
            text = text[:-1]
        if text.endswith("\r"):
            text = text[:-1]
        if not text:
            if data:
                yield event or "message", eid, "\n".join(data)
            event, eid, data = "", None, []
            continue
        if text.startswith(":"):  # a comment: the server's keep-alive
            continue
        name, _, value = text.partition(":")
        if value.startswith(" "):
            value = value[1:]
        if name == "event":
            event = value
        elif name == "data":
            data.append(value)
        elif name == "id":
            eid = value


class _Follower:
    """Reads one resource's event stream to its end, reopening it where it broke."""

    def __init__(self, http_: _Http, path: str, what: str, timeout: Optional[float]) -> None:
        self.http = http_
        self.path = path
        self.what = what
        self.timeout = timeout
        self.deadline = None if timeout is None else time.monotonic() + timeout
        self.last_event_id: Optional[str] = None
        self.retry = 2.0  # seconds before reopening after a failure (the stream's "retry:")

    def _remaining(self) -> float:
        if self.deadline is None:
            return _STREAM_READ_TIMEOUT
        left = self.deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError(f"{self.what} had not finished after {self.timeout} s")
        return min(_STREAM_READ_TIMEOUT, left)

    def _pause(self, seconds: float) -> None:
        if self.deadline is not None:
            seconds = min(seconds, max(0.0, self.deadline - time.monotonic()))
        time.sleep(seconds)

    def events(self) -> Iterator[Tuple[str, Any]]:
        """(event, data) until the caller stops; a stream that ends or breaks is
        reopened, with Last-Event-ID when one was seen, so nothing is seen twice."""
        failures = 0
        while True:
            try:
                conn, resp = self.http.stream(self.path, self.last_event_id, self._remaining())
            except ServiceError as e:
                if e.status != 503:
                    raise
                failures += 1
                if failures >= _RECONNECT_ATTEMPTS:
                    raise
                self._pause(e.retry_after if e.retry_after is not None else self.retry)
                continue
            except (OSError, http.client.HTTPException) as e:
                failures += 1
                if failures >= _RECONNECT_ATTEMPTS:
                    raise ConnectionError(
                        f"{self.what}: the event stream could not be reopened "
                        f"({_RECONNECT_ATTEMPTS} attempts): {e}"
                    ) from e
                self._pause(self.retry)
                continue
            seen = False
            try:
                for event, eid, data in _events(resp):
                    seen = True
                    if eid is not None:
                        self.last_event_id = eid
                    yield event, json.loads(data)
                    if conn.sock is not None:
                        conn.sock.settimeout(self._remaining())
                # The stream ended without the event that ends it (a proxy's
                # timeout, a server stopping): it is reopened.
            except (OSError, http.client.HTTPException) as e:
                self._remaining()  # a read that timed out at the deadline: TimeoutError
                error: Optional[BaseException] = e
            else:
                error = None
            finally:
                conn.close()
            # A stream that broke after events is reopened at once; one that gave
            # none counts as a failed attempt, so a service that keeps dropping
            # streams is not asked in a busy loop.
            if seen:
                failures = 0
                continue
            failures += 1
            if failures >= _RECONNECT_ATTEMPTS:
                raise ConnectionError(
                    f"{self.what}: {_RECONNECT_ATTEMPTS} event streams in a row ended "
                    f"without an event" + (f" (last: {error})" if error else "")
                )
            self._pause(self.retry)


def _warn(messages: Iterable[str]) -> None:
    for w in messages:
        _warnings.warn(w, SolveWarning, stacklevel=3)


class _Resource:
    """What a job and a sweep share: an id under a collection of the API, a status
    body, and DELETE's two meanings (cancel an unfinished one, delete a finished one)."""

    _collection = ""

    def __init__(self, client: "Client", id: str, body: Optional[Dict[str, Any]] = None) -> None:
        self.client = client
        self.id = id
        self.body: Dict[str, Any] = body if body is not None else {"id": id}

    def _path(self, tail: str = "") -> str:
        return f"/{self._collection}/{self.id}{tail}"

    def info(self) -> Dict[str, Any]:
        """The status body, asked afresh (``body`` keeps it)."""
        self.body = self.client._http.json("GET", self._path())
        return self.body

    def status(self) -> JobStatus:
        """queued, running, succeeded, failed or cancelled, asked afresh."""
        return JobStatus(self.info()["status"])

    def _known_finished(self) -> Optional[JobStatus]:
        status = self.body.get("status")
        return JobStatus(status) if status is not None and JobStatus(status).finished else None

    def cancel(self) -> JobStatus:
        """Stops it if it has not finished (its status after the request); a finished
        one is left as it is (its status is returned)."""
        status = self.status()
        if status.finished:
            return status
        # Between that read and this request it may finish; the service's DELETE
        # then deletes it (a 204), as delete() would.
        code, _, raw = self.client._http.request("DELETE", self._path())
        if code == 204:
            return status
        self.body = json.loads(raw)
        return JobStatus(self.body["status"])

    def delete(self) -> None:
        """Deletes it if it has finished (and cancels it if not, as cancel() does)."""
        code, _, raw = self.client._http.request("DELETE", self._path())
        if code != 204:
            self.body = json.loads(raw)


class Job(_Resource):
    """A job of the service: submit with :meth:`Client.submit`, reopen with :meth:`Client.job`.

    ``body`` is the last status body seen (at submission, listing or waiting)
    without asking the service again; :meth:`info` asks. cancel() cancels a
    queued job at once; a running one stops before its next iteration or
    line-search batch (wait() for it to end ``cancelled``: its best control so
    far is its result).
    """

    _collection = "jobs"

    def __init__(self, client: "Client", id: str, body: Optional[Dict[str, Any]] = None) -> None:
        super().__init__(client, id, body)
        self._spec: Optional[Dict[str, Any]] = None

    def __repr__(self) -> str:
        return f"<otoc.Job {self.id} {self.body.get('status', '?')}>"

    def spec(self) -> Dict[str, Any]:
        """The spec as the service solves it, every default filled in."""
        if self._spec is None:
            self._spec = self.client._http.json("GET", self._path("/spec"))
        return self._spec

    def wait(self, progress: Progress = True, timeout: Optional[float] = None) -> JobStatus:
        """Follows the job's events until it has finished; returns its final status.

        ``progress`` as for :func:`otoc.solve`: a bar (True), nothing (False or
        None), or a callable given each :class:`~otoc.Iteration` and
        :class:`~otoc.Restart` as the service reports them. A dropped stream is
        reopened with ``Last-Event-ID``, so the callable sees each iterate once
        (unless the job ran more than 512 events ahead meanwhile: then it goes on
        from the current state). ``timeout`` (seconds) raises TimeoutError.
        """
        finished = self._known_finished()
        if finished is not None:
            return finished
        iterations = (self.body.get("progress") or {}).get("iterations")
        if iterations is None and progress is True:
            iterations = (self.info().get("progress") or {}).get("iterations")
        reporter = SolveProgress(
            progress, {"solver": {"iterations": iterations or 0}}, desc=f"otoc job {self.id}"
        )
        follower = _Follower(self.client._http, self._path("/events"), f"job {self.id}", timeout)
        try:
            for event, data in follower.events():
                if event in ("status", "done"):
                    self.body = data
                    if event == "done" or JobStatus(data["status"]).finished:
                        return JobStatus(data["status"])
                elif event in ("iteration", "restart") and reporter.active:
                    reporter(event, data)
                elif event == "deleted":
                    self.info()  # raises the service's 404 for the job
                    raise AssertionError("unreachable: the job was deleted")
                elif event == "shutdown":
                    follower._pause(follower.retry)  # then reopened, on the restarted server
        finally:
            reporter.close()
        raise AssertionError("unreachable: events() ends only by raising")

    def result(
        self,
        timeout: Optional[float] = None,
        *,
        fields: Optional[Iterable[str]] = None,
        exclude: Optional[Iterable[str]] = None,
    ) -> Result:
        """The job's result, the :class:`~otoc.Result` of a local solve (with ``spec``
        as solved); waits (without progress) while the job has not finished.

        ``fields`` / ``exclude`` are the service's ``?fields=`` / ``?exclude=``
        (``J``, ``theta`` and ``status`` always stay): a large trajectory left out
        reads as None. A job that failed, or was cancelled before it ran, has no
        result: the service's 404 or 409 is raised as :class:`~otoc.ServiceError`.
        """
        if self._known_finished() is None:
            self.wait(progress=False, timeout=timeout)
        query = {
            "fields": None if fields is None else ",".join(fields),
            "exclude": None if exclude is None else ",".join(exclude),
        }
        _, _, raw = self.client._http.request("GET", self._path("/result"), query=query)
        doc = json.loads(raw)
        doc.setdefault("spec", self.spec())
        result = Result.from_json(doc)
        _warn(result.warnings)
        return result


class Sweep(_Resource):
    """A parameter sweep running on the service: submit with :meth:`Client.sweep`.
    Its cancel() cancels the points not yet finished (running ones stop within a
    pass of the solver)."""

    _collection = "sweeps"

    def __repr__(self) -> str:
        progress = self.body.get("progress") or {}
        done = f" {progress.get('done')}/{progress.get('total')}" if progress else ""
        return f"<otoc.Sweep {self.id} {self.body.get('status', '?')}{done}>"

    def wait(self, progress: Progress = True, timeout: Optional[float] = None) -> JobStatus:
        """Follows the sweep's progress until every point has finished; returns its status.

        ``progress``: a bar (True), nothing (False), or ``progress(done, total)``
        as for :func:`otoc.sweep`. ``timeout`` (seconds) raises TimeoutError.
        """
        finished = self._known_finished()
        if finished is not None:
            return finished
        reporter = SweepProgress(progress, desc=f"otoc sweep {self.id}")
        started = False
        follower = _Follower(self.client._http, self._path("/events"), f"sweep {self.id}", timeout)
        try:
            for event, data in follower.events():
                if event in ("progress", "done"):
                    self.body = data
                    done, total = data["progress"]["done"], data["progress"]["total"]
                    if reporter.active:
                        if not started:
                            reporter("points", total)
                            started = True
                        for _ in range(done - reporter.done):
                            reporter("point", None)
                    if event == "done":
                        return JobStatus(data["status"])
                elif event == "deleted":
                    self.info()  # raises the service's 404 for the sweep
                    raise AssertionError("unreachable: the sweep was deleted")
        finally:
            reporter.close()
        raise AssertionError("unreachable: events() ends only by raising")

    def points(self, columns: Optional[Iterable[str]] = None) -> Any:
        """The points finished so far, in index order: the columns of ``otoc sweep``
        (and of :func:`otoc.sweep`), as a DataFrame (a dict of columns without
        pandas). Called while the sweep runs it shows the table as it fills in."""
        from . import _column

        query = {"columns": None if columns is None else ",".join(columns)}
        table = self.client._http.json("GET", self._path("/points"), query=query)["columns"]
        data = {c: _column(v) for c, v in table.items()}
        try:
            import pandas as pd
        except ImportError:
            return data
        return pd.DataFrame(data, columns=list(table))

    def result(self, index: int) -> Result:
        """Point ``index``'s full result (solved again by the service, bit for bit,
        unless the sweep kept it: ``keep: "full"``)."""
        path = self._path(f"/points/{int(index)}")
        doc = self.client._http.json("GET", path + "/result")
        doc.setdefault("spec", self.client._http.json("GET", path)["spec"])
        return Result.from_json(doc)


class Client:
    """otoc-server at ``url`` (its root, e.g. ``http://127.0.0.1:8080``, or its
    ``/api/v1``), with the ``--api-token`` it was started with, if any.

    ``timeout`` bounds each request but an event stream's (seconds; a result
    of a 10^6-interval job takes a few to read).
    """

    def __init__(self, url: str, token: Optional[str] = None, *, timeout: float = 60.0) -> None:
        self._http = _Http(url, token, timeout)
        self.url = self._http.url

    def __repr__(self) -> str:
        return f"<otoc.Client {self.url}>"

    def health(self) -> Dict[str, Any]:
        """``GET /health``: status, store, version, node."""
        return self._http.json("GET", "/health")

    def submit(
        self,
        spec: Spec,
        *,
        overrides: Optional[Mapping[str, Any]] = None,
        idempotency_key: Optional[str] = None,
    ) -> Job:
        """Submits a job: a spec dict, a preset's name (with ``overrides``, a JSON merge
        patch of its spec), or ``{"preset", "overrides"}``. The same
        ``idempotency_key`` with the same document returns the same job again.
        Raises :class:`~otoc.ServiceInvalidSpec` (an :class:`~otoc.InvalidSpec`)
        naming the bad fields."""
        from . import _document

        headers = {} if idempotency_key is None else {"Idempotency-Key": idempotency_key}
        body = self._http.json("POST", "/jobs", body=_document(spec, overrides), headers=headers)
        return Job(self, body["id"], body)

    def job(self, id: str) -> Job:
        """A job by its id (submitted by anyone); raises the service's 404 if there is none."""
        job = Job(self, id)
        job.info()
        return job

    def _pages(
        self, what: str, status: Any, limit: Optional[int], page_size: Optional[int]
    ) -> Iterator[Dict[str, Any]]:
        if limit is not None and limit < 0:
            raise ValueError(f"limit must be >= 0 or None; got {limit}")
        cursor, given = None, 0
        while limit is None or given < limit:
            size = page_size or 100
            if limit is not None:
                size = min(size, limit - given)
            page = self._http.json(
                "GET", f"/{what}",
                query={"status": _statuses(status), "limit": size, "cursor": cursor},
            )
            for body in page[what]:
                yield body
                given += 1
            cursor = page.get("next_cursor")
            if not cursor or not page[what]:
                return

    def jobs(
        self,
        status: Union[None, str, JobStatus, Iterable[Union[str, JobStatus]]] = None,
        limit: Optional[int] = None,
        *,
        page_size: Optional[int] = None,
    ) -> Iterator[Job]:
        """The service's jobs, newest first, page after page (``page_size``, 100 by
        default, at most 1000, a request each): those with ``status`` (one or
        several), at most ``limit`` of them (None: all)."""
        for body in self._pages("jobs", status, limit, page_size):
            yield Job(self, body["id"], body)

    def sweep(self, doc: Mapping[str, Any], *, idempotency_key: Optional[str] = None) -> Sweep:
        """Submits a parameter sweep (``{"base", "axes", "mode", "keep"}``, as for
        :func:`otoc.sweep`); every point is validated first, so a bad value raises
        :class:`~otoc.ServiceInvalidSpec` at its pointer (``/axes/1/values/3``)."""
        from . import _json_text

        headers = {} if idempotency_key is None else {"Idempotency-Key": idempotency_key}
        body = self._http.json("POST", "/sweeps", body=_json_text(doc), headers=headers)
        return Sweep(self, body["id"], body)

    def sweeps(
        self,
        status: Union[None, str, JobStatus, Iterable[Union[str, JobStatus]]] = None,
        limit: Optional[int] = None,
        *,
        page_size: Optional[int] = None,
    ) -> Iterator[Sweep]:
        """The service's sweeps, newest first, as :meth:`jobs` pages its jobs."""
        for body in self._pages("sweeps", status, limit, page_size):
            yield Sweep(self, body["id"], body)
