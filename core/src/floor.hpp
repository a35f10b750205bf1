// A floor under the state (SPEC §8): maximise J subject to n(t_j) >= n_min
// (and x(t_j) >= x_min) at every point t_j = j dt/2 of the state grid, the
// RK4 half-grid, j = 1..2N (y_0 is the initial state, which no control moves).
//
// The method is the augmented Lagrangian of Powell-Hestenes-Rockafellar for
// inequalities, with lbfgsb (the exact gradient, the control set as its box)
// for each inner maximisation: with the constraint c_j = n_j - n_min and its
// quadrature weight h = dt/2,
//
//   maximise  J(u) - (h / 2 rho) sum_j [max(0, mu_j - rho c_j)^2 - mu_j^2],
//
// then mu_j <- max(0, mu_j - rho c_j); rho grows while the violation does not
// fall fast enough. The mu_j are multiplier densities per unit time: the
// discrete Lagrangian is J + sum_j h mu_j c_j, so dJ*/dn_min = -sum_j h mu_j.
//
// A floor no control holds (n(0) below it, or the violation stalls while rho
// is large) is solved instead as the max-min problem: maximise min_j n_j,
// through the soft minimum -(1/beta) log sum_j exp(-beta n_j) at growing
// beta, which is lbfgsb's objective with J's weight 0. The same serves
// "n_min": "max".
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "exact_gradient.hpp"
#include "hill_climb.hpp"
#include "lbfgsb.hpp"
#include "otoc/result.hpp"

namespace otoc::detail {

// The tolerances of a constrained solve: converged means the KKT residual
// (stationarity per unit time, complementarity, violation) is at most
// kFloorKkt, and feasible means the lowest n is at most kFloorFeasible below
// the floor.
inline constexpr double kFloorKkt = 1e-6;
inline constexpr double kFloorFeasible = 1e-7;
inline constexpr int kFloorOuter = 40;
// The largest penalty weight: above it the inner solves stall on J's rounding.
inline constexpr double kFloorMaxRho = 1e8;
// Rounds at kFloorMaxRho with the violation above 1e-4 before the floor is
// declared unholdable.
inline constexpr int kFloorStuckRounds = 3;

// The floor's constraints along one pass's half-grid: c_j = n_j - n_min (and
// x_j - x_min), with their gradients in the problem's coordinates.
template <class Problem>
struct FloorTerms {
  using State = typename Problem::State;
  double n_min = 0;
  std::optional<double> x_min;
  double h = 0;  // quadrature weight dt/2

  // The lowest plain n (and x) on the grid, j = 0..2N.
  static double lowest(const std::vector<State>& half, int k) {
    double m = std::numeric_limits<double>::infinity();
    for (const State& y : half) m = std::min(m, static_cast<double>(Problem::plain(y, k)));
    return m;
  }
};

// d(J + sum_j h mu_j c_j)/du at the pass `passes` holds: the Lagrangian's gradient.
template <class Problem>
void lagrangian_gradient(const Passes<Problem>& passes, std::span<const double> u,
                         const std::vector<double>& mu_n, const std::vector<double>& mu_x, double h,
                         std::span<double> grad) {
  using State = typename Problem::State;
  std::vector<State> terms(passes.half_grid().size(), State::Zero());
  for (std::size_t j = 0; j < terms.size(); ++j) {
    const State& y = passes.half_grid()[j];
    if (mu_n[j] != 0) terms[j] += (h * mu_n[j]) * Problem::plain_gradient(y, 1);
    if (!mu_x.empty() && mu_x[j] != 0) terms[j] += (h * mu_x[j]) * Problem::plain_gradient(y, 0);
  }
  exact_gradient(passes, u, grad, nullptr, nullptr, StateTerms<State>{&terms, 1.0});
}

struct FloorOutcome {
  MethodOutcome method;  // u, the Lagrangian's gradient, passes counted
  ConstraintReport report;
};

template <class Problem>
FloorOutcome floor_solve(Passes<Problem>& passes, const ProblemSpec& spec, std::vector<double> u0,
                         const SolveHooks& hooks, CornerGuard corner_guard) {
  using State = typename Problem::State;
  const Constraints& floor = *spec.constraints;
  const long N = passes.intervals();
  const double dt = passes.dt(), h = 0.5 * dt;
  const std::size_t M = static_cast<std::size_t>(2 * N + 1);
  const ControlBounds bounds = control_bounds(spec.problem, spec.u_max);
  const bool has_x = floor.x_min.has_value();

  // The inner solves: lbfgsb to its own tight tests (the outer loop judges).
  ProblemSpec inner = spec;
  inner.solver.theta_tolerance = 0;
  inner.solver.lbfgsb.gradient_tolerance = 1e-9;
  inner.solver.lbfgsb.f_tolerance = 0;  // no stop on a flat J before the gradient settles
  SolveHooks inner_hooks;
  inner_hooks.cancel_requested = hooks.cancel_requested;

  FloorOutcome out;
  MethodOutcome& total = out.method;
  bool broke = false;
  std::string breakdown;
  auto count = [&](const MethodOutcome& m) {
    total.forward_passes += m.forward_passes;
    total.backward_passes += m.backward_passes;
    total.gradient_passes += m.gradient_passes;
  };
  // One inner solve from u; false when it produced nothing to go on.
  auto run = [&](std::vector<double> u,
                 const AddedTerm<State>& term) -> std::optional<MethodOutcome> {
    MethodOutcome m = lbfgsb(passes, inner, std::move(u), inner_hooks, corner_guard, &term);
    count(m);
    // A breakdown ends the rounds: under the corner guard the attempt is
    // abandoned (solve() solves again in logit coordinates); otherwise the
    // last sound round's control stands.
    if (m.history.empty() || m.status == SolveStatus::breakdown || m.u.empty()) {
      broke = true;
      breakdown =
          m.status == SolveStatus::breakdown ? m.breakdown : "an inner solve returned no control";
      return std::nullopt;
    }
    return m;
  };

  ConstraintReport& rep = out.report;
  rep.n_min = floor.n_min;
  rep.n_min_max = floor.n_min_max;
  rep.x_min = floor.x_min;
  std::vector<double> mu_n(M, 0.0), mu_x(has_x ? M : 0, 0.0);
  std::vector<double> u = std::move(u0);
  SolveStatus status = SolveStatus::iterations;
  int outer = 0;

  // c_j of the pass `passes` holds.
  auto c_n = [&](std::size_t j) {
    return static_cast<double>(Problem::plain(passes.half_grid()[j], 1)) - floor.n_min;
  };
  auto c_x = [&](std::size_t j) {
    return static_cast<double>(Problem::plain(passes.half_grid()[j], 0)) - *floor.x_min;
  };
  auto violation = [&] {
    double v = 0;
    for (std::size_t j = 0; j < M; ++j) {
      v = std::max(v, -c_n(j));
      if (has_x) v = std::max(v, -c_x(j));
    }
    return v;
  };

  bool holdable = !floor.n_min_max && spec.initial.n >= floor.n_min &&
                  (!has_x || spec.initial.x >= *floor.x_min);
  bool cancelled = false;
  struct {
    double kkt = std::numeric_limits<double>::infinity();
    std::vector<double> u, mu_n, mu_x;
  } best;
  if (holdable) {
    double rho = 100;
    double last_violation = std::numeric_limits<double>::infinity();
    int stuck = 0;
    AddedTerm<State> term;
    term.value = [&](const std::vector<State>& half, std::vector<State>& grad) {
      double a = 0;
      for (std::size_t j = 1; j < M; ++j) {
        grad[j] = State::Zero();
        auto add = [&](int k, double c, double mu) {
          const double t = mu - rho * c;
          if (t > 0) {
            a -= (h / (2 * rho)) * (t * t - mu * mu);
            grad[j] += (h * t) * Problem::plain_gradient(half[j], k);
          } else {
            a += (h / (2 * rho)) * (mu * mu);
          }
        };
        add(1, static_cast<double>(Problem::plain(half[j], 1)) - floor.n_min, mu_n[j]);
        if (has_x) add(0, static_cast<double>(Problem::plain(half[j], 0)) - *floor.x_min, mu_x[j]);
      }
      grad[0] = State::Zero();
      return a;
    };
    for (outer = 1; outer <= kFloorOuter; ++outer) {
      auto m = run(u, term);
      if (!m) break;
      u = m->u;
      if (m->status == SolveStatus::cancelled) {
        cancelled = true;
        break;
      }
      // passes holds u's forward pass: update the multipliers.
      const double v = violation();
      for (std::size_t j = 1; j < M; ++j) {
        mu_n[j] = std::max(0.0, mu_n[j] - rho * c_n(j));
        if (has_x) mu_x[j] = std::max(0.0, mu_x[j] - rho * c_x(j));
      }
      std::vector<double> g(static_cast<std::size_t>(N));
      lagrangian_gradient(passes, u, mu_n, mu_x, h, g);
      ++total.gradient_passes;
      double comp = 0;
      for (std::size_t j = 1; j < M; ++j) {
        comp = std::max(comp, mu_n[j] * std::abs(c_n(j)));
        if (has_x) comp = std::max(comp, mu_x[j] * std::abs(c_x(j)));
      }
      const double kkt = std::max({projected_gradient_norm(u, g, bounds, dt), comp, v});
      if (kkt < best.kkt) best = {kkt, u, mu_n, mu_x};
      total.history.push_back({outer - 1, 0, 0, std::nullopt, 0});
      total.history.back().J = passes.forward(u);
      ++total.forward_passes;
      if (kkt <= kFloorKkt) {
        status = SolveStatus::tolerance;
        break;
      }
      // A violation that stays while rho is large: no control holds the floor.
      stuck = rho >= kFloorMaxRho && v > 1e-4 ? stuck + 1 : 0;
      if (stuck >= kFloorStuckRounds) {
        holdable = false;
        break;
      }
      // rho grows only while the floor is not yet held: a rho far above
      // what holds it makes each inner solve ill-conditioned, and mu_j - rho c_j
      // then moves the multipliers by rho times J's rounding.
      if (v > kFloorFeasible && v > 0.25 * last_violation) rho = std::min(rho * 10, kFloorMaxRho);
      last_violation = v;
    }
    if (outer > kFloorOuter) outer = kFloorOuter;
    // The round nearest a KKT point is returned: the multiplier updates of
    // later rounds can drift on J's rounding once the floor is held.
    if (holdable && !cancelled && !best.u.empty()) {
      u = best.u, mu_n = best.mu_n, mu_x = best.mu_x;
      if (best.kkt <= kFloorKkt) status = SolveStatus::tolerance;
    }
  }
  if (!holdable && !cancelled && !broke) {
    // The max-min problem: the soft minimum of n (and of x - x_min + n_min,
    // so a floor on x counts alike) at growing beta, J's weight 0.
    double beta = 0;
    AddedTerm<State> term;
    term.objective_weight = 0;
    term.value = [&](const std::vector<State>& half, std::vector<State>& grad) {
      std::vector<double> v(M);
      double low = std::numeric_limits<double>::infinity();
      for (std::size_t j = 0; j < M; ++j) {
        v[j] = static_cast<double>(Problem::plain(half[j], 1));
        if (has_x)
          v[j] = std::min(
              v[j], static_cast<double>(Problem::plain(half[j], 0)) - *floor.x_min + floor.n_min);
        low = std::min(low, v[j]);
      }
      double sum = 0;
      for (std::size_t j = 0; j < M; ++j) sum += std::exp(-beta * (v[j] - low));
      for (std::size_t j = 0; j < M; ++j) {
        const double w = std::exp(-beta * (v[j] - low)) / sum;
        const double n = static_cast<double>(Problem::plain(half[j], 1));
        const bool on_x = has_x && v[j] < n;
        grad[j] = w * Problem::plain_gradient(half[j], on_x ? 0 : 1);
      }
      return low - std::log(sum) / beta;
    };
    std::fill(mu_n.begin(), mu_n.end(), 0.0);
    std::fill(mu_x.begin(), mu_x.end(), 0.0);
    status = SolveStatus::iterations;
    for (double b : {30.0, 300.0, 3000.0, 30000.0}) {
      beta = b;
      auto m = run(u, term);
      if (!m) break;
      u = m->u;
      ++outer;
      total.history.push_back({outer - 1, passes.forward(u), 0, std::nullopt, 0});
      ++total.forward_passes;
      if (m->status == SolveStatus::cancelled) {
        cancelled = true;
        break;
      }
    }
    // No optimality test for the max-min search: its budget ran out.
    if (!cancelled && !total.history.empty()) status = SolveStatus::iterations;
  }
  if (broke && (corner_guard == CornerGuard::on || total.history.empty())) {
    total.status = SolveStatus::breakdown;
    total.breakdown = breakdown;
    total.history.clear();
    return out;
  }
  if (total.history.empty()) return out;  // broke down at u_0
  if (cancelled) status = SolveStatus::cancelled;

  // The returned control's passes, its Lagrangian gradient, and the report.
  const double J = passes.forward(u);
  passes.backward(u);
  ++total.forward_passes, ++total.backward_passes;
  total.history.back().J = J;
  std::vector<double> u_star(static_cast<std::size_t>(N));
  total.history.back().theta = passes.direction(u, u_star);  // J's own, beside the floor
  total.gradient.resize(static_cast<std::size_t>(N));
  lagrangian_gradient(passes, u, mu_n, mu_x, h, total.gradient);
  ++total.gradient_passes;

  rep.n_held = FloorTerms<Problem>::lowest(passes.half_grid(), 1);
  if (has_x)
    rep.n_held = std::min(rep.n_held, FloorTerms<Problem>::lowest(passes.half_grid(), 0) -
                                          *floor.x_min + floor.n_min);
  rep.max_violation = floor.n_min_max ? 0.0 : violation();
  rep.feasible = floor.n_min_max || (holdable && rep.max_violation <= kFloorFeasible);
  rep.multipliers = mu_n;
  if (has_x) rep.x_multipliers = mu_x;
  double comp = 0, price = 0;
  for (std::size_t j = 1; j < M; ++j) {
    comp = std::max(comp, mu_n[j] * std::abs(c_n(j)));
    if (has_x) comp = std::max(comp, mu_x[j] * std::abs(c_x(j)));
    price -= h * mu_n[j];
  }
  const double stationarity = projected_gradient_norm(u, total.gradient, bounds, dt);
  rep.kkt_residual = std::max({stationarity, comp, rep.max_violation});
  if (rep.feasible && !floor.n_min_max) rep.price = price;
  // Active arcs: the maximal runs of grid points where a multiplier is positive.
  for (std::size_t j = 1; j < M; ++j) {
    const bool on = mu_n[j] > 0 || (has_x && mu_x[j] > 0);
    if (!on) continue;
    const double t = static_cast<double>(j) * h;
    if (!rep.active_arcs.empty() && rep.active_arcs.back()[1] == t - h)
      rep.active_arcs.back()[1] = t;
    else
      rep.active_arcs.push_back({t, t});
  }
  rep.outer_iterations = outer;
  // Converged only where the floor's KKT conditions hold; the max-min
  // search is never claimed converged (it has no test of optimality).
  if (status == SolveStatus::tolerance && holdable && rep.kkt_residual > kFloorKkt)
    status = SolveStatus::iterations;
  total.status = status;
  total.u = std::move(u);
  return out;
}

}  // namespace otoc::detail
