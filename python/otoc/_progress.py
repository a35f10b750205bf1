"""Progress of a solve or a sweep: a callback, or a bar (tqdm where it is installed)."""

from __future__ import annotations

import sys
import time
from typing import Any, Callable, Optional, Union

from ._result import Iteration, Restart, Start

ProgressEvent = Union[Iteration, Restart, Start]


class _TextBar:
    """A one-line counter on standard error, for where tqdm is not installed."""

    def __init__(self, total: Optional[int], desc: str) -> None:
        self.total, self.desc, self.n, self.postfix = total, desc, 0, ""
        self._shown = 0.0

    def update(self, n: int = 1) -> None:
        self.n += n
        now = time.monotonic()
        if now - self._shown >= 0.25 or (self.total is not None and self.n >= self.total):
            self._shown = now
            self._draw()

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:
        self.postfix = text

    def refresh(self) -> None:
        self._draw()

    def reset(self, total: Optional[int] = None) -> None:
        self.n = 0
        if total is not None:
            self.total = total

    def _draw(self) -> None:
        of = f"/{self.total}" if self.total is not None else ""
        sys.stderr.write(f"\r{self.desc}: {self.n}{of} {self.postfix}".rstrip() + " ")
        sys.stderr.flush()

    def close(self) -> None:
        self._draw()
        sys.stderr.write("\n")
        sys.stderr.flush()


def make_bar(total: Optional[int], desc: str):
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return _TextBar(total, desc)
    return tqdm(total=total, desc=desc, leave=True)


class SolveProgress:
    """Turns the extension's events into the user's callback, or into a bar.

    ``progress`` is None or False (nothing), True (a bar: iterates of a single
    start, finished starts of a multi-start solve), or a callable taking each
    :class:`Iteration`, :class:`Restart` and :class:`Start` as it happens.
    """

    def __init__(self, progress: Any, spec: Optional[dict], desc: str = "otoc solve") -> None:
        self.callback: Optional[Callable[[ProgressEvent], Any]] = None
        self.bar = None
        if progress is None or progress is False:
            return
        if callable(progress):
            self.callback = progress
            return
        if progress is not True:
            raise TypeError("progress must be None, True or a callable")
        solver = (spec or {}).get("solver", {})
        starts = solver.get("starts")
        self.multi = bool(starts)
        # k = 0..iterations: one more iterate than iterations.
        total = len(starts) if starts else solver.get("iterations", 0) + 1
        self.bar = make_bar(total, desc)

    @property
    def active(self) -> bool:
        return self.callback is not None or self.bar is not None

    def __call__(self, kind: str, data: dict) -> None:
        if kind == "iteration":
            event: ProgressEvent = Iteration.from_json(data)
        elif kind == "restart":
            event = Restart.from_json(data)
        elif kind == "start":
            event = Start.from_json(data, data["index"])
        else:
            return
        if self.callback is not None:
            self.callback(event)
            return
        bar = self.bar
        if isinstance(event, Restart):
            bar.reset()
            bar.set_postfix_str(f"restarted in {event.coordinates} coordinates")
        elif isinstance(event, Iteration) and not self.multi:
            bar.update(1)
            bar.set_postfix_str(f"J {event.J:.10g}  Theta {event.theta:.3g}", refresh=False)
        elif isinstance(event, Start):
            bar.update(1)
            J = "-" if event.J is None else f"{event.J:.10g}"
            bar.set_postfix_str(f"start {event.index} J {J}", refresh=False)

    def close(self) -> None:
        if self.bar is not None:
            # A solve that stopped before its budget (a tolerance, a stalled
            # line search) is done all the same: the bar ends full.
            if self.bar.total is not None and self.bar.n < self.bar.total:
                self.bar.total = self.bar.n
                self.bar.refresh()
            self.bar.close()


class SweepProgress:
    """A sweep's points as they finish: a bar (True), or ``progress(done, total)``."""

    def __init__(self, progress: Any, desc: str = "otoc sweep") -> None:
        self.desc = desc
        self.callback: Optional[Callable[[int, int], Any]] = None
        self.bar = None
        self.show = False
        if progress is None or progress is False:
            return
        if callable(progress):
            self.callback = progress
        elif progress is True:
            self.show = True
        else:
            raise TypeError("progress must be None, a bool or a callable")
        self.total = 0
        self.done = 0

    @property
    def active(self) -> bool:
        return self.callback is not None or self.show

    def __call__(self, kind: str, data: Any) -> None:
        if kind == "points":
            self.total = int(data)
            if self.show:
                self.bar = make_bar(self.total, self.desc)
            return
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)
        if self.callback is not None:
            self.callback(self.done, self.total)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
