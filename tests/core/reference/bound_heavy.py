#!/usr/bin/python3
"""Reference optima of the bound-heavy cases, by a method independent of otoc.

For each case of CASES: SciPy's L-BFGS-B (Byrd, Lu, Nocedal, Zhu; SciPy 1.10
ships L-BFGS-B 3.0 with Morales and Nocedal's 2011 correction) with m = 10 from
u_0 = 0, minimising -J, on an exact discrete adjoint of SPEC section 3's
discretised J written here from the equations of SPEC section 2: controls held
on each interval, two classical RK4 steps of dt/2 per interval, J integrated as
an extra state of the same RK4, and the adjoint the reverse of exactly those
operations. Nothing here calls otoc.

One run per case, from u_0 = 0 with ftol = gtol = 0, so that it goes on
past SciPy's default stopping point until no step gains (then restarted,
which clears the memory, while J still rises). Recorded:
  * J_ref, the J it ends at: the optimum;
  * nfev_within_1e-7, the evaluations (each one forward pass with its
    adjoint) it took to come within 1e-7 relative of J_ref;
  * where SciPy's default rule (ftol = 2.2e-9 on the relative fall of f,
    gtol = 1e-5 on its projected gradient) would have stopped, read off the
    same iterates (the same algorithm on the same numbers up to there;
    --verify-default runs it separately and checks): nfev_default_stop and
    J_default_stop, which on several cases is well short of J_ref;
  * nfev, the larger of the two: the evaluations SciPy needs both to reach
    the optimum's J to 1e-7 and to stop by its own rule. These are "the
    reference's evaluations" against which otoc's forward passes are held;
  * the optimal control u_ref, so that a test can evaluate it with otoc.

The cases are integrated in the coordinates named in the case: "plain" (the
paper's x, n, o) or "logit" (xi = ln(x/(1-x)), eta = ln(n/(1-n)), o plain;
SPEC section 3's note). A trajectory that comes within 1e-8 of 1 in plain
coordinates keeps few digits of 1 - x, and J carries that rounding (README,
"J's digits near the corners"); such a case is solved here, and must be
compared, in logit coordinates, where J has its digits.

Before any optimisation, the adjoint is checked against complex-step
differentiation of the forward pass (no subtractive cancellation: they agree
to 1e-12 or better) on eight coordinates of each case at a random control;
central differences, swamped by J's rounding near the corners (SPEC section
7), only rule out a gross error. A trial that drives the state out of the
open box reports a large f, and SciPy's line search backtracks from it; the
count is recorded (infeasible_trials).

Usage: /usr/bin/python3 bound_heavy.py --check
(the adjoint against complex step on every case, in a minute);
       /usr/bin/python3 bound_heavy.py [OUT.json] [--only NAME]... [--jobs N] [--verify-default]
(with --only, the other cases already in OUT.json are kept);
       /usr/bin/python3 bound_heavy.py OUT.json --merge PART.json...
(joins the cases of files written with --only, in the order of CASES)
Writes tests/core/data/bound_heavy.json by default (minutes to an hour per case).
"""

import cmath
import json
import math
import multiprocessing
import os
import sys
import time

import numpy as np
import scipy
import scipy.optimize

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_OUT = os.path.normpath(os.path.join(HERE, "..", "data", "bound_heavy.json"))

# The bound-heavy cases: awareness (u >= 0) and incentive (|u| <= u_max, C2 > 0)
# in the V2 ([4.5, 4, 3, 3]) and OTOC ([7, 4, 3, 3]) regimes, A1 = [3, 1, 6, 2].
CASES = [
    {
        "name": "issue-awareness-otoc",
        "note": "the issue's visible case; x comes within 7e-12 of 1, so logit coordinates",
        "spec": {
            "problem": "awareness",
            "game": {"A0": [7, 4, 3, 3], "A1": [3, 1, 6, 2], "theta": 0.5, "gamma": 0.3},
            "initial": {"x": 0.6, "n": 0.45, "o": 0.92},
            "horizon": 35,
            "objective": {"C1": 1, "C2": 0.01},
            "solver": {"method": "lbfgsb", "iterations": 10000, "dt": 0.01, "coordinates": "logit"},
        },
    },
    {
        "name": "awareness-otoc-cheap",
        "note": "C2 = 0.001; x within 2e-12 of 1, so logit coordinates",
        "spec": {
            "problem": "awareness",
            "game": {"A0": [7, 4, 3, 3], "A1": [3, 1, 6, 2], "theta": 0.5, "gamma": 0.5},
            "initial": {"x": 0.24, "n": 0.25, "o": 0.52},
            "horizon": 50,
            "objective": {"C1": 1, "C2": 0.001},
            "solver": {"method": "lbfgsb", "iterations": 10000, "dt": 0.01, "coordinates": "logit"},
        },
    },
    {
        "name": "awareness-otoc-long",
        "note": "C2 = 0.001, gamma = 0.3; x within 2e-13 of 1, so logit coordinates",
        "spec": {
            "problem": "awareness",
            "game": {"A0": [7, 4, 3, 3], "A1": [3, 1, 6, 2], "theta": 0.5, "gamma": 0.3},
            "initial": {"x": 0.79, "n": 0.46, "o": 0.28},
            "horizon": 50,
            "objective": {"C1": 1, "C2": 0.001},
            "solver": {"method": "lbfgsb", "iterations": 10000, "dt": 0.01, "coordinates": "logit"},
        },
    },
    {
        "name": "awareness-v2",
        "note": "V2, C2 = 0.003; the state stays 5e-3 from the corners (plain coordinates)",
        "spec": {
            "problem": "awareness",
            "game": {"A0": [4.5, 4, 3, 3], "A1": [3, 1, 6, 2], "theta": 0.5, "gamma": 0.5},
            "initial": {"x": 0.68, "n": 0.36, "o": 0.39},
            "horizon": 50,
            "objective": {"C1": 1, "C2": 0.003},
            "solver": {"method": "lbfgsb", "iterations": 10000, "dt": 0.01, "coordinates": "plain"},
        },
    },
    {
        "name": "incentive-otoc-slow",
        "note": "OTOC, C2 = 0.01: J rises slowly for a thousand iterations (plain coordinates)",
        "spec": {
            "problem": "incentive",
            "game": {"A0": [7, 4, 3, 3], "A1": [3, 1, 6, 2], "theta": 0.5},
            "initial": {"x": 0.6, "n": 0.68},
            "horizon": 40,
            "objective": {"C1": 1, "C2": 0.01},
            "solver": {"method": "lbfgsb", "iterations": 10000, "dt": 0.01, "coordinates": "plain"},
        },
    },
    {
        "name": "incentive-otoc",
        "note": "OTOC, C2 = 0.01, a short horizon (plain coordinates)",
        "spec": {
            "problem": "incentive",
            "game": {"A0": [7, 4, 3, 3], "A1": [3, 1, 6, 2], "theta": 0.5},
            "initial": {"x": 0.22, "n": 0.54},
            "horizon": 20,
            "objective": {"C1": 1, "C2": 0.01},
            "solver": {"method": "lbfgsb", "iterations": 10000, "dt": 0.01, "coordinates": "plain"},
        },
    },
    {
        "name": "incentive-v2-cheap",
        "note": "V2, C2 = 0.003: over 80% of u at +-1 (plain coordinates)",
        "spec": {
            "problem": "incentive",
            "game": {"A0": [4.5, 4, 3, 3], "A1": [3, 1, 6, 2], "theta": 0.5},
            "initial": {"x": 0.25, "n": 0.4},
            "horizon": 20,
            "objective": {"C1": 1, "C2": 0.003},
            "solver": {"method": "lbfgsb", "iterations": 10000, "dt": 0.01, "coordinates": "plain"},
        },
    },
    {
        "name": "incentive-v2",
        "note": "V2, C2 = 0.01, a long horizon (plain coordinates)",
        "spec": {
            "problem": "incentive",
            "game": {"A0": [4.5, 4, 3, 3], "A1": [3, 1, 6, 2], "theta": 0.5},
            "initial": {"x": 0.79, "n": 0.2},
            "horizon": 40,
            "objective": {"C1": 1, "C2": 0.01},
            "solver": {"method": "lbfgsb", "iterations": 10000, "dt": 0.01, "coordinates": "plain"},
        },
    },
]


# ---------------------------------------------------------------- problems


def split(z, exp):
    """(s, 1 - s) for s = 1/(1 + e^-z), each to full relative precision."""
    if z.real >= 0:
        e = exp(-z)
        r = 1.0 / (1.0 + e)
        return r, e * r
    e = exp(z)
    r = 1.0 / (1.0 + e)
    return e * r, r


# The payoff entry a control shifts: w = dg/du = sign * (n or 1-n) * (x or 1-x).
TARGETS = {
    "R0": (1, False, True), "S0": (1, False, False), "T0": (-1, False, True),
    "P0": (-1, False, False), "R1": (1, True, True), "S1": (1, True, False),
    "T1": (-1, True, True), "P1": (-1, True, False),
}


class Problem:
    """f, L and their vector-Jacobian products for one spec, in one set of coordinates."""

    def __init__(self, spec, coordinates):
        g = spec["game"]
        A0 = g["A0"]
        A1 = g.get("A1", [3, 1, 6, 2])
        self.kind = spec["problem"]
        self.logit = coordinates == "logit"
        self.a0, self.b0 = A0[0] - A0[2], A0[1] - A0[3]
        self.a1, self.b1 = A1[0] - A1[2], A1[1] - A1[3]
        self.theta = g.get("theta", 0.5)
        self.gamma = g.get("gamma", 0.5)
        self.ie = 1.0 / g.get("epsilon", 1.0)
        obj = spec.get("objective", {})
        self.C1 = obj.get("C1", 1.0)
        self.C2 = obj.get("C2", 0.0)
        ctl = spec.get("control", {})
        self.u_max = ctl.get("u_max", 1.0)
        self.sign, self.uses_n, self.uses_x = TARGETS[ctl.get("target", "R0")]
        ini = spec["initial"]
        if self.kind == "incentive":
            y0 = [ini["x"], ini["n"]]
        else:
            y0 = [ini["x"], ini["n"], ini["o"]]
        if self.logit:
            y0[0] = math.log(y0[0]) - math.log1p(-y0[0])
            y0[1] = math.log(y0[1]) - math.log1p(-y0[1])
        self.y0 = tuple(y0)
        self.nx = len(y0)
        self.exp = math.exp

    def bounds(self):
        if self.kind == "incentive":
            return (-self.u_max, self.u_max)
        if self.kind == "awareness":
            return (0.0, None)
        return (None, None)

    # x, 1 - x, n, 1 - n (and o) of a state
    def xn(self, y):
        if self.logit:
            x, cx = split(y[0], self.exp)
            n, cn = split(y[1], self.exp)
        else:
            x, n = y[0], y[1]
            cx, cn = 1.0 - x, 1.0 - n
        return x, cx, n, cn

    def w_parts(self, x, cx, n, cn):
        """w, dw/dx, dw/dn of the incentive's control gain."""
        s = self.sign
        wn = n if self.uses_n else cn
        wx = x if self.uses_x else cx
        return (s * wn * wx,
                s * wn * (1.0 if self.uses_x else -1.0),
                s * (1.0 if self.uses_n else -1.0) * wx)

    def f(self, y, u):
        x, cx, n, cn = self.xn(y)
        th = self.theta
        if self.kind == "incentive":
            m = n
        else:
            m = y[2]
        a = m * self.a1 + (1.0 - m) * self.a0
        b = m * self.b1 + (1.0 - m) * self.b0
        g = a * x + b * cx
        if self.kind == "incentive":
            w = self.w_parts(x, cx, n, cn)[0]
            G = (g + w * u) * self.ie
            if self.logit:
                return (G, -1.0 + (1 + th) * x)
            return (x * cx * G, n * cn * (-1.0 + (1 + th) * x))
        o = y[2]
        if self.kind == "awareness":
            do = -(self.gamma + u) * (o - n)
        else:
            do = -self.gamma * (o - n) + o * (1.0 - o) * u
        if self.logit:
            return (g * self.ie, -1.0 + (1 + th) * x, do)
        return (x * cx * g * self.ie, n * cn * (-1.0 + (1 + th) * x), do)

    def L(self, y, u):
        n = self.xn(y)[2]
        if self.kind == "incentive":
            return self.C1 * n * n - self.C2 * u * u
        return 0.5 * (self.C1 * n * n - self.C2 * u * u)

    def vjp(self, y, u, v, wL):
        """(v^T df/dy + wL dL/dy, v^T df/du + wL dL/du) at (y, u)."""
        x, cx, n, cn = self.xn(y)
        th = self.theta
        # chain factors d(x)/d(coordinate), d(n)/d(coordinate)
        sx = x * cx if self.logit else 1.0
        sn = n * cn if self.logit else 1.0
        if self.kind == "incentive":
            a = n * self.a1 + cn * self.a0
            b = n * self.b1 + cn * self.b0
            g = a * x + b * cx
            w, w_x, w_n = self.w_parts(x, cx, n, cn)
            G = g + w * u
            gx = a - b + w_x * u           # dG/dx
            gn = (self.a1 - self.a0) * x + (self.b1 - self.b0) * cx + w_n * u  # dG/dn
            if self.logit:
                F00 = self.ie * gx * sx
                F01 = self.ie * gn * sn
                F10 = (1 + th) * sx
                F11 = 0.0
                Fu0 = self.ie * w
            else:
                F00 = self.ie * ((1 - 2 * x) * G + x * cx * gx)
                F01 = self.ie * x * cx * gn
                F10 = n * cn * (1 + th)
                F11 = (1 - 2 * n) * (-1.0 + (1 + th) * x)
                Fu0 = self.ie * x * cx * w
            Ln = 2 * self.C1 * n * sn
            Lu = -2 * self.C2 * u
            return ((v[0] * F00 + v[1] * F10, v[0] * F01 + v[1] * F11 + wL * Ln),
                    v[0] * Fu0 + wL * Lu)
        o = y[2]
        a = o * self.a1 + (1.0 - o) * self.a0
        b = o * self.b1 + (1.0 - o) * self.b0
        g = a * x + b * cx
        go = (self.a1 - self.a0) * x + (self.b1 - self.b0) * cx
        if self.logit:
            F00 = self.ie * (a - b) * sx
            F02 = self.ie * go
            F10 = (1 + th) * sx
            F11 = 0.0
        else:
            F00 = self.ie * ((1 - 2 * x) * g + x * cx * (a - b))
            F02 = self.ie * x * cx * go
            F10 = n * cn * (1 + th)
            F11 = (1 - 2 * n) * (-1.0 + (1 + th) * x)
        if self.kind == "awareness":
            F21 = (self.gamma + u) * sn
            F22 = -(self.gamma + u)
            Fu2 = -(o - n)
        else:
            F21 = self.gamma * sn
            F22 = -self.gamma + (1 - 2 * o) * u
            Fu2 = o * (1.0 - o)
        Ln = self.C1 * n * sn
        Lu = -self.C2 * u
        return ((v[0] * F00 + v[1] * F10,
                 v[1] * F11 + v[2] * F21 + wL * Ln,
                 v[0] * F02 + v[2] * F22),
                v[2] * Fu2 + wL * Lu)

    def feasible(self, y):
        for j, c in enumerate(y):
            r = c.real
            if not math.isfinite(r):
                return False
            if (not self.logit or j == 2) and not (0.0 < r < 1.0):
                return False
        return True


# ------------------------------------------------------- the pass and adjoint


def axpy(a, x, y):
    return tuple(yi + a * xi for xi, yi in zip(x, y))


def forward(p, u, dt, keep=False):
    """J under the control u (one value per interval); None if infeasible.
    With keep, also the stage points of every RK4 step for the adjoint."""
    h = 0.5 * dt
    y = p.y0
    J = 0.0
    stages = [] if keep else None
    f, L = p.f, p.L
    for i in range(len(u)):
        ui = u[i]
        for _ in range(2):
            k1 = f(y, ui)
            y2 = axpy(0.5 * h, k1, y)
            k2 = f(y2, ui)
            y3 = axpy(0.5 * h, k2, y)
            k3 = f(y3, ui)
            y4 = axpy(h, k3, y)
            k4 = f(y4, ui)
            J += (h / 6) * (L(y, ui) + 2 * L(y2, ui) + 2 * L(y3, ui) + L(y4, ui))
            if keep:
                stages.append((y, y2, y3, y4))
            y = tuple(yj + (h / 6) * (a + 2 * b + 2 * c + d)
                      for yj, a, b, c, d in zip(y, k1, k2, k3, k4))
        if not p.feasible(y):
            return (None, None) if keep else None
    return (J, stages) if keep else J


def gradient(p, u, dt, stages):
    """dJ/du_i: reverse mode through every operation of forward()."""
    h = 0.5 * dt
    N = len(u)
    grad = np.zeros(N)
    ybar = (0.0,) * p.nx
    vjp = p.vjp
    for i in range(N - 1, -1, -1):
        ui = u[i]
        ubar = 0.0
        for s in (1, 0):
            y, y2, y3, y4 = stages[2 * i + s]
            # y+ = y + h/6 (k1 + 2 k2 + 2 k3 + k4); J += h/6 (L1 + 2 L2 + 2 L3 + L4)
            k4b = tuple((h / 6) * c for c in ybar)
            y4b, ub = vjp(y4, ui, k4b, h / 6)
            ubar += ub
            k3b = tuple((h / 3) * c + h * d for c, d in zip(ybar, y4b))  # y4 = y + h k3
            y3b, ub = vjp(y3, ui, k3b, h / 3)
            ubar += ub
            k2b = tuple((h / 3) * c + 0.5 * h * d for c, d in zip(ybar, y3b))  # y3 = y + h/2 k2
            y2b, ub = vjp(y2, ui, k2b, h / 3)
            ubar += ub
            k1b = tuple((h / 6) * c + 0.5 * h * d for c, d in zip(ybar, y2b))  # y2 = y + h/2 k1
            y1b, ub = vjp(y, ui, k1b, h / 6)
            ubar += ub
            ybar = tuple(a + b + c + d + e for a, b, c, d, e in zip(ybar, y4b, y3b, y2b, y1b))
        grad[i] = ubar
    return grad


class Objective:
    """f = -J and its gradient for SciPy, counting evaluations."""

    def __init__(self, p, dt):
        self.p, self.dt = p, dt
        self.calls = 0
        self.best = -math.inf
        self.infeasible = 0

    def __call__(self, u):
        self.calls += 1
        J, stages = forward(self.p, u.tolist(), self.dt, keep=True)
        if J is None:
            # An infeasible trial (the state left the open box: a cheap
            # control's large trial step makes the o-equation stiff): no J.
            # SciPy's line search then backtracks from a large f, as otoc's
            # does; the count is reported.
            self.infeasible += 1
            return 1e30, np.zeros(len(u))
        self.best = max(self.best, J)
        self.last_J = J
        self.last_grad = -gradient(self.p, u.tolist(), self.dt, stages)
        return -J, self.last_grad


# ------------------------------------------------------------------ checks


def check_adjoint(p, dt, N, rng, label):
    """The adjoint against complex step (every problem, at a random control)
    and central differences, on a few coordinates. Raises if they disagree."""
    lo, hi = p.bounds()
    scale = 0.5 if hi is None else 0.5 * hi
    u = rng.uniform(0.0 if lo == 0.0 else -scale, scale, N).tolist()
    J, stages = forward(p, u, dt, keep=True)
    assert J is not None, label + ": the check's control is infeasible"
    g = gradient(p, u, dt, stages)
    p.exp = cmath.exp
    worst_cs = 0.0
    worst_fd = 0.0
    for i in sorted(set([0, N // 3, N // 2, N - 1] + rng.integers(0, N, 4).tolist())):
        step = 1e-30
        uc = [complex(v) for v in u]
        uc[i] += 1j * step
        cs = forward(p, uc, dt).imag / step
        worst_cs = max(worst_cs, abs(cs - g[i]) / max(abs(g[i]), 1e-300))
        e = 1e-5
        up, um = list(u), list(u)
        up[i] += e
        um[i] -= e
        fd = (forward(p, up, dt) - forward(p, um, dt)) / (2 * e)
        worst_fd = max(worst_fd, abs(fd - g[i]) / max(abs(g[i]), 1e-300))
    p.exp = math.exp
    print(f"  {label}: adjoint vs complex step {worst_cs:.1e}, vs central differences "
          f"{worst_fd:.1e} (relative, worst of 8 coordinates)", flush=True)
    # Complex step is the check; central differences only rule out a gross
    # error, since near the corners J's rounding noise swamps them (SPEC 7).
    assert worst_cs < 1e-10, label + ": the adjoint disagrees with complex step"
    assert worst_fd < 1e-2, label + ": the adjoint disagrees with central differences"
    return worst_cs


def projected_norm(u, dJ, lo, hi, dt):
    """otoc's gradient_norm: max_i |P dJ/du_i| / dt."""
    m = 0.0
    for ui, gi in zip(u, dJ):
        if (lo is not None and ui <= lo and gi < 0) or (hi is not None and ui >= hi and gi > 0):
            continue
        m = max(m, abs(gi))
    return m / dt


# ------------------------------------------------------------------ solving


def scipy_projected_gradient(x, g, lo, hi):
    """L-BFGS-B's own stationarity measure (projgr in lbfgsb.f): the max-norm
    of P(x - g) - x, g the gradient of the minimised f."""
    m = 0.0
    for xi, gi in zip(x, g):
        if gi < 0:
            gi = max(xi - hi, gi) if hi is not None else gi
        elif lo is not None:
            gi = min(xi - lo, gi)
        m = max(m, abs(gi))
    return m


class Recorder:
    """Per iteration of a SciPy run: evaluations so far, J, and whether
    SciPy's default stopping rule (ftol = 2.22e-9 on the relative fall of f,
    gtol = 1e-5 on projgr) would have stopped there."""

    FTOL, GTOL = 2.220446049250313e-09, 1e-05

    def __init__(self, obj, lo, hi, start_evaluations=0):
        self.obj, self.lo, self.hi = obj, lo, hi
        self.start = start_evaluations
        self.rows = []  # (evaluations, J)
        self.default_stop = None  # (evaluations, J, which test)
        self.f_last = None

    def __call__(self, xk):
        obj = self.obj
        J, g = obj.last_J, obj.last_grad
        evaluations = self.start + obj.calls
        self.rows.append((evaluations, J))
        if self.default_stop is None and self.start == 0:
            f = -J
            fold = self.f_last
            if scipy_projected_gradient(xk.tolist(), g.tolist(), self.lo, self.hi) <= self.GTOL:
                self.default_stop = (evaluations, J, "projected gradient")
            elif fold is not None and fold - f <= self.FTOL * max(abs(fold), abs(f), 1.0):
                self.default_stop = (evaluations, J, "relative reduction of f")
        self.f_last = -J


def solve_case(case, index, verify_default):
    rng = np.random.default_rng(20 + index)
    spec = case["spec"]
    coords = spec["solver"].get("coordinates", "plain")
    dt = spec["solver"]["dt"]
    N = int(round(spec["horizon"] / dt))
    p = Problem(spec, coords)
    print(f"{case['name']}: {spec['problem']}, {N} intervals, {coords} coordinates", flush=True)
    check_adjoint(p, dt, N, rng, case["name"])
    lo, hi = p.bounds()
    bounds = [(lo, hi)] * N
    t0 = time.time()

    # From u_0 = 0 with ftol = gtol = 0, so that the run goes on past SciPy's
    # default stopping point (the same iterates up to there: the same
    # algorithm on the same numbers) until no step gains; then restarted
    # (which clears the memory) while J still rises.
    rows = []
    u = np.zeros(N)
    J = -math.inf
    evaluations = 0
    infeasible = 0
    default_stop = None
    for restart in range(20):
        obj = Objective(p, dt)
        rec = Recorder(obj, lo, hi, evaluations)
        if restart == 0:
            J0 = forward(p, u.tolist(), dt)  # SciPy's first evaluation
            rows.append((1, J0))
            rec.f_last = -J0
        res = scipy.optimize.minimize(obj, u, jac=True, method="L-BFGS-B", bounds=bounds,
                                      callback=rec,
                                      options={"maxcor": 10, "maxfun": 100000, "maxiter": 100000,
                                               "ftol": 0.0, "gtol": 0.0})
        infeasible += obj.infeasible
        evaluations += obj.calls
        rows.extend(rec.rows)
        if restart == 0:
            default_stop = rec.default_stop
            first_message = str(res.message)
        gain = -float(res.fun) - J
        if not gain > 0:
            break
        u, J = res.x, -float(res.fun)
        if gain <= 1e-15 * abs(J):
            break
    Jopt, stages = forward(p, u.tolist(), dt, keep=True)
    if Jopt != J:
        print(f"  note: J(u) recomputed {Jopt!r}, SciPy's fun {J!r}", flush=True)
    dJ = gradient(p, u.tolist(), dt, stages)
    gnorm = projected_norm(u.tolist(), dJ.tolist(), lo, hi, dt)
    to_optimum = next(e for e, Jk in rows if abs(Jk - Jopt) <= 1e-7 * abs(Jopt))
    if lo is not None and hi is not None:
        on_bound = float(np.mean((u <= lo) | (u >= hi)))
    elif lo is not None:
        on_bound = float(np.mean(u <= lo))
    else:
        on_bound = 0.0
    margin = corner_margin(p, u.tolist(), dt)
    seconds = round(time.time() - t0, 1)
    print(f"  SciPy's default stop: nfev {default_stop[0]}, J {default_stop[1]:.10f} "
          f"({(default_stop[1] - Jopt) / abs(Jopt):+.1e} relative; {default_stop[2]})", flush=True)
    print(f"  optimum: J {Jopt:.12f} after {evaluations} evaluations ({first_message}), within "
          f"1e-7 after {to_optimum}; {infeasible} infeasible trials; gradient_norm {gnorm:.1e}, "
          f"{100 * on_bound:.0f}% of u on a bound, closest to a corner {margin:.1e} "
          f"({seconds} s)", flush=True)
    if verify_default:
        obj = Objective(p, dt)
        r = scipy.optimize.minimize(obj, np.zeros(N), jac=True, method="L-BFGS-B", bounds=bounds,
                                    options={"maxcor": 10, "maxfun": 100000, "maxiter": 100000})
        print(f"  default run: nfev {r.nfev}, J {-r.fun:.10f}: {r.message}", flush=True)
        assert r.nfev == default_stop[0] and -r.fun == default_stop[1], "default stop misread"
    return {
        "name": case["name"],
        "note": case["note"],
        "spec": spec,
        "coordinates": coords,
        "J_ref": Jopt,
        "nfev": max(to_optimum, default_stop[0]),
        "nfev_within_1e-7": to_optimum,
        "nfev_default_stop": default_stop[0],
        "J_default_stop": default_stop[1],
        "default_stop_test": default_stop[2],
        "evaluations_total": evaluations,
        "infeasible_trials": infeasible,
        "gradient_norm_ref": gnorm,
        "on_bound": on_bound,
        "corner_margin": margin,
        "u_ref": [float(v) for v in u],
    }


def corner_margin(p, u, dt):
    """The smallest of y and 1 - y (x and n; o in plain terms) along the half-grid."""
    h = 0.5 * dt
    y = p.y0
    m = 1.0
    for i in range(len(u)):
        for _ in range(2):
            k1 = p.f(y, u[i])
            k2 = p.f(axpy(0.5 * h, k1, y), u[i])
            k3 = p.f(axpy(0.5 * h, k2, y), u[i])
            k4 = p.f(axpy(h, k3, y), u[i])
            y = tuple(yj + (h / 6) * (a + 2 * b + 2 * c + d)
                      for yj, a, b, c, d in zip(y, k1, k2, k3, k4))
            x, cx, n, cn = p.xn(y)
            m = min(m, x, cx, n, cn)
            if p.nx == 3:
                m = min(m, y[2], 1 - y[2])
    return m


def main(argv):
    out = DEFAULT_OUT
    only = []
    jobs = 1
    merge = []
    verify_default = False
    args = list(argv)
    while args:
        a = args.pop(0)
        if a == "--only":
            only.append(args.pop(0))
        elif a == "--verify-default":
            verify_default = True
        elif a == "--jobs":
            jobs = int(args.pop(0))
        elif a == "--check":
            # The adjoint against complex step on every case, nothing solved.
            for i, case in enumerate(CASES):
                spec = case["spec"]
                dt = spec["solver"]["dt"]
                p = Problem(spec, spec["solver"].get("coordinates", "plain"))
                check_adjoint(p, dt, int(round(spec["horizon"] / dt)),
                              np.random.default_rng(20 + i), case["name"])
            return
        elif a == "--merge":
            merge.extend(args)
            args = []
        else:
            out = a
    if merge:
        results = []
        for part in merge:
            with open(part) as fh:
                results.extend(json.load(fh)["cases"])
        by_name = {r["name"]: r for r in results}
        results = [by_name[c["name"]] for c in CASES if c["name"] in by_name]
        todo = []
    todo = [] if merge else [(case, i, verify_default) for i, case in enumerate(CASES)
            if not only or case["name"] in only]
    if merge:
        pass
    elif jobs > 1:
        with multiprocessing.Pool(jobs) as pool:
            results = pool.starmap(solve_case, todo)
    else:
        results = [solve_case(*t) for t in todo]
    # The specs as CASES has them now (the solver's method and iterations are
    # otoc's; this script reads dt and coordinates only).
    specs = {c["name"]: c for c in CASES}
    for r in results:
        r["spec"] = specs[r["name"]]["spec"]
        r["note"] = specs[r["name"]]["note"]
    if only and os.path.exists(out):
        # --only: the other cases stay as the file has them
        with open(out) as fh:
            kept = {c["name"]: c for c in json.load(fh)["cases"]}
        kept.update({r["name"]: r for r in results})
        results = [kept[c["name"]] for c in CASES if c["name"] in kept]
    doc = {
        "generator": "tests/core/reference/bound_heavy.py",
        "method": f"scipy.optimize.minimize(method='L-BFGS-B', maxcor=10) from u_0 = 0, SciPy "
                  f"{scipy.__version__}, NumPy {np.__version__}, on this script's exact discrete "
                  "adjoint, with ftol = gtol = 0 (then restarted) until no step gains: J_ref and "
                  "u_ref where it ends; nfev_within_1e-7 the evaluations to come within 1e-7 of "
                  "J_ref; nfev_default_stop and J_default_stop where SciPy's default ftol and gtol "
                  "stop the same run; nfev the larger of the two counts",
        "cases": results,
    }
    with open(out, "w") as fh:
        json.dump(doc, fh, indent=1)
        fh.write("\n")
    print("wrote " + out)


if __name__ == "__main__":
    main(sys.argv[1:])
