"""otoc: optimal control of evolutionary games with environmental feedback.

The C++ core and its JSON codec, from Python. Specs are plain dicts in the
JSON contract of the CLI and the service (``otoc.preset("fig4a")`` is one),
validated by the codec: a bad one raises :class:`InvalidSpec` naming the field
as a JSON pointer, exactly as the CLI would. ::

    import otoc
    r = otoc.solve("fig4a")                  # a preset by name, or a spec dict
    r.J, r.status, r.convergence             # 8.63..., Status.iterations, ...
    r.t, r.x, r.u                            # NumPy arrays over the solver's memory
    r.history                                # J, theta, step per iterate (DataFrame)
    df = otoc.sweep({"base": {"preset": "fig4a"},
                     "axes": [{"path": "/objective/C2", "logspace": [0.001, 1, 7]}]})

Solves release the GIL (threads solve in parallel) and stop on Ctrl-C.
Plots are in :mod:`otoc.plot` (matplotlib); :class:`Client` drives otoc-server
(:mod:`otoc.client`).
"""

from __future__ import annotations

import json
import warnings as _warnings
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple, Union

from . import _otoc
from ._errors import FieldError, InvalidSpec, SolveWarning
from ._progress import SolveProgress, SweepProgress
from ._result import (
    Convergence,
    FixedPoint,
    Iteration,
    Preset,
    Regime,
    Restart,
    Result,
    Simulation,
    Start,
    Stats,
    Status,
    Trajectory,
)

__version__ = "0.1.0"

__all__ = [
    "Convergence",
    "FieldError",
    "FixedPoint",
    "InvalidSpec",
    "Iteration",
    "Preset",
    "Regime",
    "Restart",
    "Result",
    "Simulation",
    "SolveWarning",
    "Start",
    "Stats",
    "Status",
    "Trajectory",
    "defaults",
    "preset",
    "presets",
    "regime",
    "simulate",
    "solve",
    "sweep",
    "validate",
]

Spec = Union[str, Mapping[str, Any]]


# --- specs as JSON text -------------------------------------------------------------------


def _pointer_token(key: Any) -> str:
    return str(key).replace("~", "~0").replace("/", "~1")


def _jsonable(value: Any) -> Any:
    """NumPy values as the plain values JSON holds (json.dumps's default hook)."""
    tolist = getattr(value, "tolist", None)
    if tolist is not None and type(value).__module__ == "numpy":
        return tolist()
    raise TypeError(value)


def _not_json(doc: Any, pointer: str = "", seen: Optional[set] = None) -> Optional[FieldError]:
    """The first value of `doc` that JSON cannot hold, with its pointer."""
    seen = set() if seen is None else seen
    if isinstance(doc, (str, int, float, bool)) or doc is None:
        return None
    if type(doc).__module__ == "numpy" and hasattr(doc, "tolist"):
        return _not_json(doc.tolist(), pointer, seen)
    if id(doc) in seen:
        return FieldError(pointer, "refers to itself (a circular reference)")
    seen.add(id(doc))
    try:
        if isinstance(doc, Mapping):
            for key, value in doc.items():
                if not isinstance(key, (str, int, float, bool)) and key is not None:
                    return FieldError(pointer, f"has a key of type {type(key).__name__}, not str")
                bad = _not_json(value, f"{pointer}/{_pointer_token(key)}", seen)
                if bad:
                    return bad
            return None
        if isinstance(doc, (list, tuple)):
            for i, value in enumerate(doc):
                bad = _not_json(value, f"{pointer}/{i}", seen)
                if bad:
                    return bad
            return None
    finally:
        seen.discard(id(doc))
    return FieldError(pointer, f"is a {type(doc).__name__}, which JSON cannot hold")


def _json_text(doc: Any) -> str:
    """`doc` as JSON text for the codec's reader (NaN and infinities are written as
    such, for the reader to refuse by pointer, as it refuses them in a file)."""
    try:
        return json.dumps(doc, allow_nan=True, default=_jsonable, separators=(",", ":"))
    except (TypeError, ValueError, RecursionError):
        bad = _not_json(doc) or FieldError("", "is not a JSON document")
        raise InvalidSpec(f"{bad.pointer}: {bad.message}", [bad]) from None


def _document(spec: Spec, overrides: Optional[Mapping[str, Any]]) -> str:
    """The text of a spec, a preset's name, or a {"preset", "overrides"} body."""
    if isinstance(spec, str):
        doc: Any = {"preset": spec}
        if overrides is not None:
            doc["overrides"] = overrides
    elif overrides is not None:
        if not (isinstance(spec, Mapping) and "preset" in spec):
            raise TypeError(
                "overrides= applies to a preset (its name, or {'preset': name}); "
                "change a spec dict itself"
            )
        if "overrides" in spec:
            raise TypeError("give the overrides either in the document or as overrides=")
        doc = {**spec, "overrides": overrides}
    else:
        doc = spec
    return _json_text(doc)


def _warn(messages, stacklevel: int = 3) -> None:
    for w in messages:
        _warnings.warn(w, SolveWarning, stacklevel=stacklevel)


# --- presets and defaults -----------------------------------------------------------------


def presets() -> List[Preset]:
    """The paper's examples (SPEC §6): each one's spec and published numbers."""
    return [Preset(**p) for p in _otoc.presets()]


def preset(name: str) -> Dict[str, Any]:
    """A preset's spec, ready for :func:`solve` or :func:`simulate` (a fresh dict)."""
    for p in _otoc.presets():
        if p["name"] == name:
            return p["spec"]
    names = ", ".join(p["name"] for p in _otoc.presets())
    raise KeyError(f"no preset named {name!r} (presets: {names})")


def defaults(problem: str) -> Dict[str, Any]:
    """Every default of a problem ("incentive", "propaganda", "awareness") or a
    simulation model ("game", "opinion"); game.A0 and initial must still be given."""
    d = _otoc.defaults()
    for group in ("problems", "simulations"):
        if problem in d[group]:
            return d[group][problem]
    choices = ", ".join([*d["problems"], *d["simulations"]])
    raise ValueError(f"no problem or model named {problem!r} (choose from {choices})")


def validate(spec: Spec, *, overrides: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """The problem spec as it would be solved, every default filled in; raises
    :class:`InvalidSpec` for a bad one."""
    return _otoc.canonical_spec(_document(spec, overrides), "solve")


# --- solving ------------------------------------------------------------------------------


def solve(
    spec: Spec,
    progress: Union[None, bool, Callable[[Any], Any]] = None,
    *,
    overrides: Optional[Mapping[str, Any]] = None,
) -> Result:
    """Solves a control problem: a spec dict, a preset's name, or {"preset", "overrides"}.

    ``progress``: True shows a bar (tqdm where installed) per iterate, or per
    start of a multi-start solve; a callable is called in this thread with each
    :class:`Iteration`, :class:`Restart` and finished :class:`Start`. The GIL is
    released while the core solves, so other threads run and solve meanwhile.
    Ctrl-C stops the solve within one line-search batch and raises
    KeyboardInterrupt. The result's warnings are also issued as
    :class:`SolveWarning`. Raises :class:`InvalidSpec` for a bad spec.
    """
    text = _document(spec, overrides)
    reporter = SolveProgress(
        progress, _otoc.canonical_spec(text, "solve") if progress is True else None
    )
    try:
        native = _otoc.solve(text, reporter if reporter.active else None)
    finally:
        reporter.close()
    result = Result._from_native(native)
    _warn(result.warnings)
    return result


def simulate(spec: Spec, *, overrides: Optional[Mapping[str, Any]] = None) -> Simulation:
    """Runs the uncontrolled (or fixed-control) dynamics of a simulation spec or preset."""
    sim = Simulation(_otoc.simulate(_document(spec, overrides)))
    _warn(sim.warnings)
    return sim


def regime(
    spec: Optional[Spec] = None,
    *,
    A0: Optional[Any] = None,
    A1: Optional[Any] = None,
    theta: Optional[float] = None,
    epsilon: Optional[float] = None,
) -> Regime:
    """The regime of a game (SPEC §4): label, outcome, fixed points and eigenvalues.

    Either a document (``{"game": {...}}``, or any problem or simulation spec, or
    a preset's name) or the game's fields: ``otoc.regime(A0=[7, 4, 3, 3], theta=0.5)``.
    """
    given = {k: v for k, v in dict(A0=A0, A1=A1, theta=theta, epsilon=epsilon).items() if v is not None}
    if spec is not None and given:
        raise TypeError("give either a spec or the game's fields, not both")
    if isinstance(spec, str):
        spec = preset(spec)
    doc = spec if spec is not None else {"game": given}
    return Regime.from_json(_otoc.regime(_json_text(doc)))


# --- sweeps -------------------------------------------------------------------------------


def _shard(shard: Union[None, str, Tuple[int, int]]) -> Tuple[int, int]:
    if shard is None:
        return 0, 1
    if isinstance(shard, str):
        try:
            i, n = (int(v) for v in shard.split("/"))
        except ValueError:
            raise ValueError(f"shard takes 'I/N' or (I, N), e.g. '0/4'; got {shard!r}") from None
    else:
        i, n = shard
    if not (0 <= i < n):
        raise ValueError(f"shard I/N needs 0 <= I < N; got {i}/{n}")
    return i, n


def _column(values: List[Any]):
    """A sweep column as NumPy (numbers; integers with gaps as pandas' Int64 or a masked
    array) or as a list (text, lists, or nothing but None)."""
    present = [v for v in values if v is not None]
    if not present or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in present
    ):
        return values
    import numpy as np

    if all(isinstance(v, int) for v in present):
        if len(present) == len(values):
            return np.array(values, dtype=np.int64)
        try:
            import pandas as pd
        except ImportError:
            mask = np.array([v is None for v in values])
            return np.ma.masked_array([0 if v is None else v for v in values], mask=mask, dtype=np.int64)
        return pd.array(values, dtype="Int64")
    return np.array([np.nan if v is None else v for v in values], dtype=np.float64)


def sweep(
    doc: Mapping[str, Any],
    threads: Optional[int] = None,
    shard: Union[None, str, Tuple[int, int]] = None,
    progress: Union[bool, Callable[[int, int], Any]] = True,
):
    """Solves every point of a parameter sweep, as ``otoc sweep`` does: the same rows,
    columns and numbers (each point solved by the codec's solve_point).

    ``doc`` is a sweep document ({"base", "axes", "mode", "keep"}). ``threads``
    points are solved at once (default: one per hardware thread); ``shard``
    ("I/N" or (I, N)) keeps only the points with index % N == I. ``progress``:
    a bar (True; tqdm where installed), nothing (False), or a callable
    ``progress(done, total)``. Returns a pandas DataFrame in index order (a
    dict of columns without pandas); with keep = "full" a column "result"
    holds each point's :class:`Result` (None for a failed point).
    """
    if threads is None:
        threads = _otoc.HARDWARE_THREADS
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= 1024:
        raise ValueError(f"threads must be an integer in [1, 1024]; got {threads!r}")
    i, n = _shard(shard)
    reporter = SweepProgress(progress)
    try:
        columns, table, full = _otoc.sweep(
            _json_text(doc), threads, i, n, reporter if reporter.active else None
        )
    finally:
        reporter.close()
    data = {c: _column(table[c]) for c in columns}
    if full is not None:
        columns.append("result")
        data["result"] = [None if d is None else Result.from_json(d) for d in full]
    try:
        import pandas as pd
    except ImportError:
        return data
    return pd.DataFrame(data, columns=columns)


# The service's client (standard library only) uses the helpers above.
from ._errors import ServiceError, ServiceInvalidSpec  # noqa: E402
from .client import Client, Job, JobStatus, Sweep  # noqa: E402

__all__ += ["Client", "Job", "JobStatus", "ServiceError", "ServiceInvalidSpec", "Sweep"]
__all__.sort()
