"""Plots of otoc's results with matplotlib, in the dashboard's colours and words.

Each function draws on ``ax`` (a new figure's axes when None) and returns the
Axes, so that several compose into one figure::

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.5))
    otoc.plot.states(r, ax=a)
    otoc.plot.history(r, ax=b)

The numbers come from the result or from the core (the regime map asks the
core for each cell's label); nothing here computes the model.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from . import _otoc
from ._result import Regime, Result, Simulation

# The dashboard's light theme (static/js/theme.js, static/js/regime.js): the
# Okabe-Ito palette for the lines, and the states told apart by dash pattern too.
COLORS = {
    "x": "#0072B2",
    "n": "#009E73",
    "o": "#E69F00",
    "u": "#D55E00",
    "phi": "#CC79A7",
    "after": "#333333",
    "fixed": "#000000",
    "ink": "#1f2937",
    "muted": "#4b5563",
    "band": (100 / 255, 116 / 255, 139 / 255, 0.12),
}
RUN_COLORS = ["#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#000000", "#8a7a00"]
REGIME_COLORS = {
    "TOC1": "#f6c9c4",
    "TOC2": "#f3ddc0",
    "TOC3": "#e9b9b1",
    "TOC4": "#f7e3d7",
    "V1": "#cfe8d5",
    "V2": "#bfe0e6",
    "OTOC": "#ddd0ee",
    "boundary": "#999999",
}
NAMES = {"x": "x cooperators", "n": "n environment", "o": "o opinion", "u": "u control"}
# The dashboard's axis titles (static/js/charts.js).
LABELS = {
    "t": "time t",
    "state": "state (fraction)",
    "u": "control u",
    "k": "iteration k",
    "J": "J(u_k)",
    "theta": "|Θ(u_k)|",
    "x": "x (cooperators)",
    "n": "n (environment)",
    "phi": "switching function φ",
}
# CSS pixels of the dashboard's dashes at a line width of 2: in units of line width here.
_DASH = {"x": "-", "n": (0, (4.5, 2)), "o": (0, (1, 1.5)), "after": (0, (2.5, 1.5))}

Run = Union[Result, Simulation]


def _axes(ax):
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=(6.4, 3.6))[1]


def _after_band(ax, Tf: float, end: float, with_label: bool = True) -> None:
    """The uncontrolled continuation: shaded from T_f, a dashed line at T_f, as the dashboard."""
    if end <= Tf:
        return
    ax.axvspan(Tf, end, color=COLORS["band"], lw=0, zorder=0)
    ax.axvline(Tf, color=COLORS["muted"], lw=1, ls=(0, (4, 3)), zorder=1)
    if with_label:
        ax.annotate(
            "after T_f: no control",
            xy=(Tf, 1),
            xycoords=("data", "axes fraction"),
            xytext=(4, -4),
            textcoords="offset points",
            va="top",
            fontsize=8,
            color=COLORS["ink"],
        )


def states(
    run: Run,
    ax=None,
    *,
    variables: Sequence[str] = ("x", "n", "o"),
    after: bool = True,
    legend: bool = True,
):
    """The states x, n (and o) over time, with the uncontrolled continuation after T_f."""
    ax = _axes(ax)
    Tf, end = run.t[-1], run.t[-1]
    for v in variables:
        y = getattr(run, v, None)
        if y is None:
            continue
        t, values = run.t, y
        cont = getattr(run, "after", None)
        if after and cont is not None and len(cont.t) > 1 and getattr(cont, v) is not None:
            t = np.concatenate([run.t, cont.t[1:]])
            values = np.concatenate([y, getattr(cont, v)[1:]])
            end = t[-1]
        ax.plot(t, values, color=COLORS[v], ls=_DASH[v], lw=1.6, label=NAMES[v])
    if after:
        _after_band(ax, Tf, end)
    ax.set_xlim(0, end)
    ax.set_ylim(0, 1)
    ax.set_xlabel(LABELS["t"])
    shown = [v for v in variables if getattr(run, v, None) is not None]
    ax.set_ylabel(NAMES[shown[0]] if len(shown) == 1 else LABELS["state"])
    if legend:
        ax.legend(loc="best", fontsize=8, framealpha=0.9)
    return ax


def control(
    run: Result,
    ax=None,
    *,
    after: bool = False,
    scale: str = "linear",
    label: Optional[str] = None,
):
    """The control u(t), held on each grid interval. ``after=True`` extends the time
    axis over the uncontrolled continuation (as :func:`states` draws it), where there
    is no control; ``scale="symlog"`` shows both spikes and small values."""
    ax = _axes(ax)
    t = run.t
    u = np.append(run.u, run.u[-1]) if len(run.u) else run.u
    ax.step(t, u, where="post", color=COLORS["u"], lw=1.4, label=label or NAMES["u"])
    end = t[-1]
    if after and len(run.after.t) > 1:
        end = run.after.t[-1]
        _after_band(ax, t[-1], end, with_label=False)
    if scale == "symlog":
        ax.set_yscale("symlog", linthresh=0.01)
    ax.set_xlim(0, end)
    ax.set_xlabel(LABELS["t"])
    ax.set_ylabel(LABELS["u"] + (" (symmetric log scale)" if scale == "symlog" else ""))
    return ax


def history(run: Result, ax=None, *, value: str = "J", label: Optional[str] = None, color=None):
    """J(u_k), or |Theta(u_k)| on a log scale (``value="theta"``), per iteration k."""
    ax = _axes(ax)
    h = run.history
    k = np.asarray(h["k"])
    if value == "J":
        y, ylabel, c = np.asarray(h["J"]), LABELS["J"], COLORS["x"]
    elif value == "theta":
        y, ylabel, c = np.abs(np.asarray(h["theta"])), LABELS["theta"], COLORS["u"]
        ax.set_yscale("log")
    else:
        raise ValueError('value is "J" or "theta"')
    ax.plot(k, y, color=color or c, lw=1.6, marker="o", ms=2.5, label=label)
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(LABELS["k"])
    ax.set_ylabel(ylabel)
    return ax


def phase(
    run: Run,
    ax=None,
    *,
    fixed_points: bool = True,
    after: bool = True,
    color: Optional[str] = None,
    label: Optional[str] = None,
):
    """The (x, n) phase portrait: the trajectory (its continuation after T_f dashed),
    a dot at the start, and the interior fixed points of the game (the core's)."""
    ax = _axes(ax)
    c = color or COLORS["x"]
    ax.plot(run.x, run.n, color=c, lw=1.4, label=label or "trajectory")
    _arrows(ax, run.x, run.n, c)
    cont = getattr(run, "after", None)
    if after and cont is not None and len(cont.t) > 1:
        ax.plot(
            cont.x, cont.n, color=color or COLORS["after"], lw=1.2, ls=_DASH["after"],
            label=None if color else "after T_f (no control)",
        )
        _arrows(ax, cont.x, cont.n, color or COLORS["after"], count=3)
    ax.plot(run.x[0], run.n[0], "o", color=color or COLORS["fixed"], ms=5,
            label=None if color else "start")
    if fixed_points:
        game = _game(run)
        reg = run.regime if isinstance(run, Simulation) else Regime.from_json(
            _otoc.regime(_json({"game": game}))
        )
        inside = [p for p in reg.fixed_points if 0 < p.x < 1 and 0 < p.n < 1]
        for p in inside:
            ax.plot(p.x, p.n, "x", color=COLORS["fixed"], ms=7, mew=2,
                    label=f"fixed point ({p.kind})")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel(LABELS["x"])
    ax.set_ylabel(LABELS["n"])
    return ax


def _arrows(ax, xs, ns, color, count: int = 4) -> None:
    """Arrowheads at even steps along a path, pointing the way time runs."""
    xs, ns = np.asarray(xs), np.asarray(ns)
    if len(xs) < 3:
        return
    length = np.concatenate([[0], np.cumsum(np.hypot(np.diff(xs), np.diff(ns)))])
    if length[-1] == 0:
        return
    for j in range(1, count + 1):
        i = int(np.searchsorted(length, length[-1] * j / (count + 1)))
        i = min(max(i, 1), len(xs) - 1)
        ax.annotate(
            "", xy=(xs[i], ns[i]), xytext=(xs[i - 1], ns[i - 1]),
            arrowprops=dict(arrowstyle="-|>", color=color, lw=0, mutation_scale=11),
        )


def switching(run: Result, ax=None):
    """The switching function phi(t) of the incentive problem, its zeros (the switching
    times) and the sign of the bang-bang control."""
    if run.switching_function is None:
        raise ValueError("a switching function is the incentive problem's only")
    ax = _axes(ax)
    ax.axhline(0, color=COLORS["muted"], lw=0.8)
    ax.plot(run.t, run.switching_function, color=COLORS["phi"], lw=1.4, label="φ switching function")
    for s in run.switching_times:
        ax.axvline(s, color=COLORS["u"], lw=0.8, ls=(0, (2, 2)))
    if len(run.switching_times):
        ax.plot([], [], color=COLORS["u"], lw=0.8, ls=(0, (2, 2)),
                label=f"switching times ({len(run.switching_times)})")
    ax.set_xlim(0, run.t[-1])
    ax.set_xlabel(LABELS["t"])
    ax.set_ylabel(LABELS["phi"])
    ax.legend(loc="best", fontsize=8)
    return ax


def _game(source: Any) -> Mapping[str, Any]:
    if isinstance(source, (Result, Simulation)):
        return source.spec["game"]
    if isinstance(source, Mapping) and "game" in source:
        return source["game"]
    if isinstance(source, Mapping):
        return source
    raise TypeError("a Result, a Simulation, a spec or a game {A0, A1, theta}")


def _json(doc) -> str:
    import json

    return json.dumps(doc)


def regime_map(
    game: Any = None,
    ax=None,
    *,
    extent: Optional[float] = None,
    resolution: int = 240,
    mark: bool = True,
    points: Optional[Mapping[str, Sequence[float]]] = None,
):
    """The regime map of the paper's Figure 1: the (b0, a0) = (S0 - P0, R0 - T0) plane for
    the game's A1 and theta, each region in the dashboard's colour and label, A0 marked.

    ``game`` is a result, a simulation, a spec or a game dict; each cell's label is
    the core's classification. ``points`` marks more payoffs A0 = [R0, S0, T0, P0]
    by name, e.g. ``{"OTOC": [7, 4, 3, 3]}``.
    """
    ax = _axes(ax)
    g = dict(_game(game)) if game is not None else {"A0": [4.5, 4, 3, 3]}
    R0, S0, T0, P0 = g["A0"]
    a0, b0 = R0 - T0, S0 - P0
    marks = {"A0": (a0, b0)} if mark else {}
    for name, (r, s, t, p) in (points or {}).items():
        marks[name] = (r - t, s - p)
    reach = max(max(abs(a), abs(b)) for a, b in marks.values()) if marks else 0
    L = extent or max(5, math.ceil(1.3 * reach))
    centers = (np.arange(resolution) + 0.5) / resolution * 2 * L - L
    B, A = np.meshgrid(centers, centers[::-1])
    labels = _otoc.regime_labels(_json({"game": g}), A.ravel().tolist(), B.ravel().tolist())
    names = list(REGIME_COLORS)
    index = np.array([names.index(lab) for lab in labels]).reshape(A.shape)
    from matplotlib.colors import ListedColormap

    ax.imshow(
        index, extent=(-L, L, -L, L), cmap=ListedColormap(list(REGIME_COLORS.values())),
        vmin=-0.5, vmax=len(names) - 0.5, interpolation="nearest", aspect="auto",
    )
    for i, name in enumerate(names):
        cells = index == i
        if name == "boundary" or cells.sum() < 0.002 * index.size:
            continue
        y, x = np.mean(A[cells]), np.mean(B[cells])
        for ma, mb in marks.values():
            if math.hypot(x - mb, y - ma) < 0.12 * L:
                y += (0.1 if y >= ma else -0.1) * L  # keep clear of a marker
        ax.text(x, y, name, ha="center", va="center", fontsize=10, weight="semibold", color="#1f2937")
    ax.axhline(0, color="black", lw=0.8, alpha=0.55)
    ax.axvline(0, color="black", lw=0.8, alpha=0.55)
    for name, (ma, mb) in marks.items():
        ax.plot(mb, ma, "o", color="#111111", mec="white", mew=1.5, ms=8)
        ax.annotate(name, (mb, ma), xytext=(6, 4), textcoords="offset points", weight="semibold")
    ax.set_xlim(-L, L)
    ax.set_ylim(-L, L)
    ax.set_xlabel("b0 = S0 − P0")
    ax.set_ylabel("a0 = R0 − T0")
    return ax


def _edges(values: np.ndarray):
    """Cell edges around sorted axis values, and whether the axis is logarithmic."""
    v = np.asarray(values, dtype=float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5]), False
    log = bool(len(v) >= 3 and np.all(v > 0) and np.allclose(np.diff(np.log(v)), np.log(v[1] / v[0])))
    w = np.log(v) if log else v
    mid = (w[1:] + w[:-1]) / 2
    e = np.concatenate([[w[0] - (mid[0] - w[0])], mid, [w[-1] + (w[-1] - mid[-1])]])
    return (np.exp(e) if log else e), log


def sweep_map(
    table: Any,
    value: str = "J",
    ax=None,
    *,
    x: Optional[str] = None,
    y: Optional[str] = None,
    boundaries: bool = True,
    cmap: str = "viridis",
):
    """A two-axis sweep as a heatmap of ``value`` (viridis, as the dashboard), with
    lines between points of different regimes (the core's labels of the points'
    games) and a dot on each point whose solve did not converge.

    ``table`` is what :func:`otoc.sweep` returned; ``x`` and ``y`` default to its
    first two axes.
    """
    import pandas as pd

    df = table if isinstance(table, pd.DataFrame) else pd.DataFrame(table)
    axes = list(df.columns[1 : list(df.columns).index("status")])
    x = x or axes[0]
    if y is None:
        if len(axes) < 2:
            raise ValueError("a heatmap needs two axes; this sweep has one")
        y = axes[1]
    ax = _axes(ax)
    xs, ys = np.sort(df[x].unique()), np.sort(df[y].unique())
    grid = np.full((len(ys), len(xs)), np.nan)
    regimes = np.full((len(ys), len(xs)), None, dtype=object)
    unconverged = []
    for _, row in df.iterrows():
        i, j = int(np.searchsorted(ys, row[y])), int(np.searchsorted(xs, row[x]))
        v = row[value]
        grid[i, j] = np.nan if v is None or pd.isna(v) else float(v)
        regimes[i, j] = row.get("regime")
        if row.get("convergence") not in (None, "converged"):
            unconverged.append((row[x], row[y]))
    xe, xlog = _edges(xs)
    ye, ylog = _edges(ys)
    mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(grid), cmap=cmap, shading="flat")
    ax.figure.colorbar(mesh, ax=ax, label=value)
    if xlog:
        ax.set_xscale("log")
    if ylog:
        ax.set_yscale("log")
    if boundaries and "regime" in df.columns:
        segments = []
        for i in range(len(ys)):
            for j in range(len(xs)):
                if j + 1 < len(xs) and regimes[i, j] != regimes[i, j + 1]:
                    segments.append([(xe[j + 1], ye[i]), (xe[j + 1], ye[i + 1])])
                if i + 1 < len(ys) and regimes[i, j] != regimes[i + 1, j]:
                    segments.append([(xe[j], ye[i + 1]), (xe[j + 1], ye[i + 1])])
        if segments:
            from matplotlib.collections import LineCollection

            # A light line inside a dark one: visible on every colour of the map.
            ax.add_collection(LineCollection(segments, colors="black", linewidths=3))
            ax.add_collection(LineCollection(segments, colors="white", linewidths=1.2))
            found = ", ".join(sorted(set(r for r in regimes.ravel() if r is not None)))
            ax.plot([], [], color="black", lw=2, label=f"regime boundary ({found})")
    if unconverged:
        ux, uy = zip(*unconverged)
        ax.plot(ux, uy, "o", color="white", mec="black", ms=4, ls="", label="not converged")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=7, frameon=False)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    return ax


def runs(results: Sequence[Result], labels: Sequence[str], variable: str = "n", ax=None):
    """One state (or ``"u"``) of several results on one axes, one colour per run."""
    ax = _axes(ax)
    for i, (r, lab) in enumerate(zip(results, labels)):
        color = RUN_COLORS[i % len(RUN_COLORS)]
        if variable == "u":
            ax.step(r.t, np.append(r.u, r.u[-1]), where="post", color=color, lw=1.3, label=lab)
        else:
            ax.plot(r.t, getattr(r, variable), color=color, lw=1.5, label=lab)
    ax.set_xlabel(LABELS["t"])
    ax.set_ylabel(NAMES.get(variable, variable))
    ax.legend(fontsize=8)
    return ax
