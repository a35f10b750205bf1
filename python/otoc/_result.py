"""What a solve, a simulation and a regime request give back, as Python types.

A :class:`Result` is made either from a local solve (its arrays are NumPy views
of the solver's own memory, no copies) or from the JSON document of a result
(``Result.from_json``: what ``otoc solve`` prints, or what the service returns
for a job), and it looks the same either way.
"""

from __future__ import annotations

import enum
import json
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _otoc


class _Name(str, enum.Enum):
    """An enum whose values are the codec's names; it compares equal to them."""

    def __str__(self) -> str:
        return self.value

    __format__ = str.__format__


# The values come from the core, the one place they are defined.
Status = _Name("Status", [(n, n) for n in _otoc.STATUSES], module=__name__, qualname="Status")
Status.__doc__ = (
    "Why a solve stopped: iterations (the budget ran out), tolerance (a convergence test "
    "passed), line_search_stalled, cancelled, breakdown (a numerical failure), time_limit (the "
    "service's time limit for a job stopped it)."
)
Convergence = _Name(
    "Convergence", [(n, n) for n in _otoc.CONVERGENCES], module=__name__, qualname="Convergence"
)
Convergence.__doc__ = (
    "The core's verdict on a solve: converged, not_converged, or undetermined (cut short)."
)


def _enum(cls, value):
    try:
        return cls(value)
    except ValueError:  # a name from a newer otoc (e.g. a result read from a service)
        return value


@dataclass(frozen=True)
class Iteration:
    """One iterate u_k: J(u_k), Theta(u_k), and the step taken from it (None for the last)."""

    k: int
    J: float
    theta: float
    step: Optional[float]
    backtracks: Optional[int]

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> "Iteration":
        return cls(d["k"], d["J"], d["theta"], d.get("step"), d.get("backtracks"))


@dataclass(frozen=True)
class Restart:
    """The solver abandoned its iterates and starts again at k = 0 in other coordinates."""

    coordinates: str
    reason: str

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> "Restart":
        return cls(d["coordinates"], d["reason"])


@dataclass(frozen=True)
class Start:
    """One start of a multi-start solve (J, theta, gradient_norm None when it has no solution)."""

    index: int
    guess: Dict[str, Any]
    J: Optional[float]
    theta: Optional[float]
    gradient_norm: Optional[float]
    status: Status
    iterations: int

    @classmethod
    def from_json(cls, d: Mapping[str, Any], index: int) -> "Start":
        return cls(
            d.get("index", index),
            dict(d["guess"]),
            d["J"],
            d["theta"],
            d["gradient_norm"],
            _enum(Status, d["status"]),
            d["iterations"],
        )


@dataclass(frozen=True)
class Stats:
    """Passes over the grid, summed over every attempt and start, and the solve's wall time."""

    forward_passes: int
    backward_passes: int
    gradient_passes: int
    solve_ms: float

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> "Stats":
        return cls(
            d["forward_passes"], d["backward_passes"], d.get("gradient_passes", 0), d["solve_ms"]
        )


@dataclass(frozen=True)
class Trajectory:
    """States on the grid t_i = i*dt (``o`` is None for the game model)."""

    t: np.ndarray
    x: np.ndarray
    n: np.ndarray
    o: Optional[np.ndarray] = None


def _readonly(values) -> np.ndarray:
    a = np.array(values, dtype=np.float64)
    a.setflags(write=False)
    return a


def _arrays_of(doc: Mapping[str, Any]) -> Dict[str, Optional[np.ndarray]]:
    """The arrays of a result's JSON document, under the names Result uses."""

    def opt(d: Mapping[str, Any], key: str) -> Optional[np.ndarray]:
        return _readonly(d[key]) if key in d else None

    tr = doc.get("trajectory", {})
    lam = tr.get("lambda", {})
    after = doc.get("after", {})
    out: Dict[str, Optional[np.ndarray]] = {
        "t": _readonly(tr.get("t", [])),
        "x": _readonly(tr.get("x", [])),
        "n": _readonly(tr.get("n", [])),
        "o": opt(tr, "o"),
        "u": _readonly(tr.get("u", [])),
        "lambda_x": _readonly(lam.get("x", [])),
        "lambda_n": _readonly(lam.get("n", [])),
        "lambda_o": opt(lam, "o"),
        "switching_function": opt(tr, "switching_function"),
        "switching_times": opt(doc, "switching_times"),
    }
    for key in ("t", "x", "n"):
        out["after_" + key] = _readonly(after.get(key, []))
    out["after_o"] = opt(after, "o")
    return out


def _history(records: Sequence[Mapping[str, Any]]):
    """J, Theta, step and backtracks per iterate: a DataFrame, or a dict of arrays without pandas.

    ``step`` is NaN and ``backtracks`` missing (pandas' NA, or masked) for the
    last iterate, from which no step was taken.
    """
    k = np.array([r["k"] for r in records], dtype=np.int64)
    J = np.array([r["J"] for r in records], dtype=np.float64)
    theta = np.array([r["theta"] for r in records], dtype=np.float64)
    step = np.array([np.nan if r["step"] is None else r["step"] for r in records], dtype=np.float64)
    backtracks = [r.get("backtracks") for r in records]
    try:
        import pandas as pd
    except ImportError:
        missing = np.array([b is None for b in backtracks], dtype=bool)
        counts = np.array([0 if b is None else b for b in backtracks], dtype=np.int64)
        return {
            "k": k,
            "J": J,
            "theta": theta,
            "step": step,
            "backtracks": np.ma.masked_array(counts, mask=missing),
        }
    return pd.DataFrame(
        {
            "k": k,
            "J": J,
            "theta": theta,
            "step": step,
            "backtracks": pd.array(backtracks, dtype="Int64"),
        }
    )


class Result:
    """A solved control problem.

    Scalars: ``J``, ``theta`` (Theta(u) <= 0), ``gradient_norm`` (None without
    a solution), ``status`` (:class:`Status`), ``convergence``
    (:class:`Convergence`) and ``convergence_reason``, ``iterations_done``,
    ``coordinates``, ``breakdown`` (what broke down, or None), ``warnings``,
    ``stats`` (:class:`Stats`), ``starts`` (:class:`Start` of each start of a
    multi-start solve; empty otherwise), ``spec`` (the spec as solved, every
    default filled in) and ``history`` (per iterate k: J, theta, step,
    backtracks; a pandas DataFrame, or a dict of arrays without pandas).

    Arrays (read-only NumPy, float64) on the grid t_i = i*dt: ``t``, ``x``,
    ``n``, ``o`` (None for the incentive problem), ``u`` (one value per
    interval, N), the costate ``lambda_x``, ``lambda_n``, ``lambda_o`` (in the
    coordinates solved in: for logit the first two are lambda_xi, lambda_eta),
    ``switching_function`` and ``switching_times`` (incentive only, else
    None), and ``after``, the uncontrolled continuation (:class:`Trajectory`).
    """

    def __init__(
        self,
        document: Mapping[str, Any],
        arrays: Mapping[str, Optional[np.ndarray]],
        native: Optional[Any] = None,
    ) -> None:
        d = document
        self._native = native
        self._document = document if native is None else None
        self.J: Optional[float] = d.get("J")
        self.theta: Optional[float] = d.get("theta")
        self.gradient_norm: Optional[float] = d.get("gradient_norm")
        self.coordinates: str = d["coordinates"]
        self.status: Status = _enum(Status, d["status"])
        self.convergence: Convergence = _enum(Convergence, d["convergence"])
        self.convergence_reason: str = d.get("convergence_reason", "")
        self.iterations_done: int = d["iterations_done"]
        self.breakdown: Optional[str] = d.get("breakdown")
        self.warnings: Tuple[str, ...] = tuple(d.get("warnings", ()))
        self.stats = Stats.from_json(d["stats"])
        self.starts: Tuple[Start, ...] = tuple(
            Start.from_json(s, i) for i, s in enumerate(d.get("starts", ()))
        )
        self.spec: Optional[Dict[str, Any]] = d.get("spec")
        self._records = d["history"]
        self._history = None
        a = arrays
        self.t: np.ndarray = a["t"]
        self.x: np.ndarray = a["x"]
        self.n: np.ndarray = a["n"]
        self.o: Optional[np.ndarray] = a["o"]
        self.u: np.ndarray = a["u"]
        self.lambda_x: np.ndarray = a["lambda_x"]
        self.lambda_n: np.ndarray = a["lambda_n"]
        self.lambda_o: Optional[np.ndarray] = a["lambda_o"]
        self.switching_function: Optional[np.ndarray] = a["switching_function"]
        self.switching_times: Optional[np.ndarray] = a["switching_times"]
        self.after = Trajectory(a["after_t"], a["after_x"], a["after_n"], a["after_o"])

    @classmethod
    def _from_native(cls, native) -> "Result":
        return cls(native.document(), native.arrays(), native)

    @classmethod
    def from_json(
        cls, document: Union[str, Mapping[str, Any]], spec: Optional[Mapping[str, Any]] = None
    ) -> "Result":
        """A result from its JSON document (text or parsed): ``otoc solve``'s output, a job's result.

        ``spec`` is the spec it was solved with, where the document does not hold it.
        """
        doc = json.loads(document) if isinstance(document, str) else dict(document)
        if spec is not None and "spec" not in doc:
            doc["spec"] = dict(spec)
        return cls(doc, _arrays_of(doc))

    @property
    def history(self):
        """J, Theta, step and backtracks per iterate k (made on first use: a DataFrame
        costs about a millisecond, which a solve in a loop need not pay)."""
        if self._history is None:
            self._history = _history(self._records)
        return self._history

    @property
    def has_solution(self) -> bool:
        """False only after a breakdown at u_0: then J is None and the arrays are empty."""
        return self.J is not None

    @property
    def trajectory(self) -> Trajectory:
        """The states under the final control, on the control grid."""
        return Trajectory(self.t, self.x, self.n, self.o)

    def to_json(self, indent: Optional[int] = None) -> str:
        """The result's JSON document with its spec: exactly what ``otoc solve`` prints
        (``indent=2``: ``otoc solve --pretty``), without the final newline."""
        width = -1 if indent is None else indent
        if self._native is not None:
            return self._native.to_json(width)
        return _otoc.canonical_json(json.dumps(self._document), width)

    def __repr__(self) -> str:
        problem = (self.spec or {}).get("problem", "?")
        J = "None" if self.J is None else f"{self.J:.10g}"
        theta = "None" if self.theta is None else f"{self.theta:.4g}"
        return (
            f"<otoc.Result {problem} J={J} theta={theta} status={self.status} "
            f"convergence={self.convergence} iterations_done={self.iterations_done}>"
        )


@dataclass(frozen=True)
class FixedPoint:
    """A fixed point of the uncontrolled (x, n) dynamics and the eigenvalues of its Jacobian."""

    x: float
    n: float
    kind: str
    eigenvalues: Tuple[complex, complex]


@dataclass(frozen=True)
class Regime:
    """The game's regime (SPEC §4, the paper's Figure 1) as the core classifies it."""

    label: str
    outcome: str
    a0: float
    b0: float
    G0: float
    G1: float
    Delta: float
    rho: Optional[float]
    fixed_points: Tuple[FixedPoint, ...]
    warnings: Tuple[str, ...] = field(default=())

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> "Regime":
        points = tuple(
            FixedPoint(
                p["x"], p["n"], p["kind"], tuple(complex(e["re"], e["im"]) for e in p["eigenvalues"])
            )
            for p in d["fixed_points"]
        )
        return cls(
            d["label"],
            d["outcome"],
            d["a0"],
            d["b0"],
            d["G0"],
            d["G1"],
            d["Delta"],
            d.get("rho"),
            points,
            tuple(d.get("warnings", ())),
        )


class Simulation:
    """An uncontrolled (or fixed-control) simulation: ``t``, ``x``, ``n``, ``o``
    (None for the game model), ``u`` (the fixed control, or None), ``regime``,
    ``warnings`` and ``spec``."""

    def __init__(self, native) -> None:
        d = native.document()
        a = native.arrays()
        self._native = native
        self.t: np.ndarray = a["t"]
        self.x: np.ndarray = a["x"]
        self.n: np.ndarray = a["n"]
        self.o: Optional[np.ndarray] = a["o"]
        self.u: Optional[np.ndarray] = a["u"]
        self.regime = Regime.from_json(d["regime"])
        self.warnings: Tuple[str, ...] = tuple(d.get("warnings", ()))
        self.spec: Dict[str, Any] = d["spec"]

    @property
    def trajectory(self) -> Trajectory:
        return Trajectory(self.t, self.x, self.n, self.o)

    def to_json(self, indent: Optional[int] = None) -> str:
        """Exactly what ``otoc simulate`` prints, without the final newline."""
        return self._native.to_json(-1 if indent is None else indent)

    def __repr__(self) -> str:
        return (
            f"<otoc.Simulation {self.spec.get('model')} {self.regime.label} "
            f"horizon={self.spec.get('horizon')} points={len(self.t)}>"
        )


@dataclass(frozen=True)
class Preset:
    """One of the paper's examples: its spec and the numbers the paper published."""

    name: str
    kind: str  # "solve" or "simulate"
    description: str
    spec: Dict[str, Any]
    published_J: Optional[float]
    published_theta: Optional[float]
    paper_seconds: Optional[float]
    independent_J: Optional[float]
