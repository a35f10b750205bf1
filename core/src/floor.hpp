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
// A floor no control holds, and "n_min": "max": the rounds aim at the floor
// (or at n(0), the highest any control could hold, when the floor is above it
// or "max" is asked); where they stall while rho is large, the control of the
// round with the highest lowest n starts the max-min search: maximise
// min_j log n_j through its soft minimum -(1/beta) log sum_j exp(-beta log
// n_j) at growing beta, J at weight 1e-3 beside it, each beta's control kept
// only if it holds a higher floor. If that search holds the floor asked for,
// the rounds start again from its control.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <utility>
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
inline constexpr double kFloorFeasible = 1e-6;
inline constexpr int kFloorOuter = 40;
// The penalty weight a cold start's rounds begin at.
inline constexpr double kFloorStartRho = 100;
// The largest penalty weight: above it the inner solves stall on J's rounding.
inline constexpr double kFloorMaxRho = 1e8;
// Rounds at kFloorMaxRho with the violation above 1e-4 before the floor is
// declared unholdable.
inline constexpr int kFloorStuckRounds = 3;
// J's weight in the max-min search, beside the soft minimum of log n: enough
// to keep an unbounded control finite, too little to move the floor held.
inline constexpr double kFloorMaxMinWeight = 1e-3;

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

// The state gradients of sum_j h mu_j c_j at the pass `passes` holds, for
// the reverse sweep (StateTerms): the floor's share of the Lagrangian.
template <class Problem>
std::vector<typename Problem::State> lagrangian_terms(const Passes<Problem>& passes,
                                                      const std::vector<double>& mu_n,
                                                      const std::vector<double>& mu_x, double h) {
  using State = typename Problem::State;
  std::vector<State> terms(passes.half_grid().size(), State::Zero());
  for (std::size_t j = 0; j < terms.size(); ++j) {
    const State& y = passes.half_grid()[j];
    if (mu_n[j] != 0) terms[j] += (h * mu_n[j]) * Problem::plain_gradient(y, 1);
    if (!mu_x.empty() && mu_x[j] != 0) terms[j] += (h * mu_x[j]) * Problem::plain_gradient(y, 0);
  }
  return terms;
}

// d(J + sum_j h mu_j c_j)/du at the pass `passes` holds: the Lagrangian's gradient.
template <class Problem>
void lagrangian_gradient(const Passes<Problem>& passes, std::span<const double> u,
                         const std::vector<double>& mu_n, const std::vector<double>& mu_x, double h,
                         std::span<double> grad) {
  using State = typename Problem::State;
  const std::vector<State> terms = lagrangian_terms(passes, mu_n, mu_x, h);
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
  auto c_n = [&](std::size_t j, double a) {
    return static_cast<double>(Problem::plain(passes.half_grid()[j], 1)) - a;
  };
  auto c_x = [&](std::size_t j) {
    return static_cast<double>(Problem::plain(passes.half_grid()[j], 0)) - *floor.x_min;
  };
  auto violation = [&](double a) {
    double v = 0;
    for (std::size_t j = 0; j < M; ++j) {
      v = std::max(v, -c_n(j, a));
      if (has_x) v = std::max(v, -c_x(j));
    }
    return v;
  };

  bool holdable = !floor.n_min_max && spec.initial.n >= floor.n_min &&
                  (!has_x || spec.initial.x >= *floor.x_min);
  bool cancelled = false;
  struct Best {
    double kkt = std::numeric_limits<double>::infinity();
    std::vector<double> u, mu_n, mu_x;
    double rho = 0;
  };
  double penalty = 0;  // the returned round's

  // The augmented-Lagrangian rounds from u with the multipliers at 0; false
  // when the violation stayed while rho was large (no round held the floor).
  // The control of the rounds whose lowest n is highest: where they cannot
  // hold the floor, the max-min search starts there, not from the last round,
  // whose control a large rho may have driven far off.
  std::vector<double> closest;
  double closest_n = -std::numeric_limits<double>::infinity();
  auto augmented = [&](double target_floor, const std::vector<double>* mu0, double rho0) -> bool {
    Best best;
    if (mu0) {
      mu_n = *mu0;
      mu_n[0] = 0;  // y_0 is no constraint: no control moves it
    } else {
      std::fill(mu_n.begin(), mu_n.end(), 0.0);
    }
    std::fill(mu_x.begin(), mu_x.end(), 0.0);
    double rho = rho0;
    double last_violation = std::numeric_limits<double>::infinity();
    int stuck = 0;
    bool held = true;
    AddedTerm<State> term;
    term.judge_by_slope = true;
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
        add(1, static_cast<double>(Problem::plain(half[j], 1)) - target_floor, mu_n[j]);
        if (has_x) add(0, static_cast<double>(Problem::plain(half[j], 0)) - *floor.x_min, mu_x[j]);
      }
      grad[0] = State::Zero();
      return a;
    };
    for (int round = 1; round <= kFloorOuter; ++round) {
      ++outer;
      auto m = run(u, term);
      if (!m) {
        held = false;  // the rounds broke down before they held the floor
        break;
      }
      u = m->u;
      if (m->status == SolveStatus::cancelled) {
        cancelled = true;
        break;
      }
      // passes holds u's forward pass: update the multipliers.
      const double v = violation(target_floor);
      for (std::size_t j = 1; j < M; ++j) {
        mu_n[j] = std::max(0.0, mu_n[j] - rho * c_n(j, target_floor));
        if (has_x) mu_x[j] = std::max(0.0, mu_x[j] - rho * c_x(j));
      }
      std::vector<double> g(static_cast<std::size_t>(N));
      lagrangian_gradient(passes, u, mu_n, mu_x, h, g);
      ++total.gradient_passes;
      double comp = 0;
      for (std::size_t j = 1; j < M; ++j) {
        comp = std::max(comp, mu_n[j] * std::abs(c_n(j, target_floor)));
        if (has_x) comp = std::max(comp, mu_x[j] * std::abs(c_x(j)));
      }
      const double kkt = std::max({projected_gradient_norm(u, g, bounds, dt), comp, v});
      if (kkt < best.kkt) best = {kkt, u, mu_n, mu_x, rho};
      if (const double low = FloorTerms<Problem>::lowest(passes.half_grid(), 1); low > closest_n)
        closest_n = low, closest = u;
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
        held = false;
        break;
      }
      // rho grows only while the floor is not yet held: a rho far above
      // what holds it makes each inner solve ill-conditioned, and mu_j - rho c_j
      // then moves the multipliers by rho times J's rounding.
      if (v > kFloorFeasible && v > 0.25 * last_violation) rho = std::min(rho * 10, kFloorMaxRho);
      last_violation = v;
    }
    // The round nearest a KKT point is returned: the multiplier updates of
    // later rounds can drift on J's rounding once the floor is held.
    if (held && !cancelled && !best.u.empty()) {
      u = best.u, mu_n = best.mu_n, mu_x = best.mu_x, penalty = best.rho;
      if (best.kkt <= kFloorKkt) status = SolveStatus::tolerance;
    }
    return held;
  };

  // The max-min search from u: the soft minimum of log n (and of log(n_ref
  // x / x_min), so a floor on x counts alike) at growing beta. The logarithm
  // keeps the gradient from vanishing with n after a collapse, and makes the
  // soft minimum's error log(2N+1)/beta relative; J enters at a small weight
  // so that an unbounded control (propaganda, awareness) stays finite, where
  // its RK4 steps and costate remain sound.
  const double n_ref = floor.n_min_max ? 1.0 : floor.n_min;
  // The floor the pass `passes` holds, x's counted at the scale n_ref / x_min.
  auto held_floor = [&] {
    double m = FloorTerms<Problem>::lowest(passes.half_grid(), 1);
    if (has_x)
      m = std::min(m, n_ref * FloorTerms<Problem>::lowest(passes.half_grid(), 0) / *floor.x_min);
    return m;
  };
  auto max_min = [&] {
    double beta = 0;
    AddedTerm<State> term;
    term.objective_weight = kFloorMaxMinWeight;
    term.value = [&](const std::vector<State>& half, std::vector<State>& grad) {
      std::vector<double> v(M);
      std::vector<int> on(M, 1);
      double low = std::numeric_limits<double>::infinity();
      for (std::size_t j = 0; j < M; ++j) {
        v[j] = std::log(static_cast<double>(Problem::plain(half[j], 1)));
        if (has_x) {
          const double vx =
              std::log(n_ref * static_cast<double>(Problem::plain(half[j], 0)) / *floor.x_min);
          if (vx < v[j]) v[j] = vx, on[j] = 0;
        }
        low = std::min(low, v[j]);
      }
      double sum = 0;
      for (std::size_t j = 0; j < M; ++j) sum += std::exp(-beta * (v[j] - low));
      for (std::size_t j = 0; j < M; ++j) {
        const double w = std::exp(-beta * (v[j] - low)) / sum;
        const double q = static_cast<double>(Problem::plain(half[j], on[j]));
        grad[j] = (w / q) * Problem::plain_gradient(half[j], on[j]);
      }
      return low - std::log(sum) / beta;
    };
    // The soft minimum is a surrogate: each beta's control is kept only if
    // it holds a higher floor than the best so far.
    const auto& held = held_floor;
    passes.forward(u);
    ++total.forward_passes;
    double best_held = held();
    std::vector<double> best_u = u;
    for (double b : {10.0, 100.0, 1000.0, 10000.0}) {
      beta = b;
      auto m = run(best_u, term);
      if (!m) break;
      ++outer;
      total.history.push_back({outer - 1, passes.forward(m->u), 0, std::nullopt, 0});
      ++total.forward_passes;
      if (held() > best_held) best_held = held(), best_u = m->u;
      if (m->status == SolveStatus::cancelled) {
        cancelled = true;
        break;
      }
    }
    u = std::move(best_u);
    passes.forward(u);
    ++total.forward_passes;
    std::fill(mu_n.begin(), mu_n.end(), 0.0);
    std::fill(mu_x.begin(), mu_x.end(), 0.0);
    penalty = 0;
    // No optimality test for the max-min search: its budget ran out.
    status = SolveStatus::iterations;
  };

  // The constant control on the control set that holds the highest floor: a
  // start the max-min search cannot end below (where the rounds break down
  // in a stiff cycle, a constant control still holds what it holds). A grid
  // over the set (log-spaced where it is unbounded), then golden section on
  // the best point's bracket; forward passes only.
  auto constant_start = [&]() -> std::pair<std::vector<double>, double> {
    std::vector<double> grid;
    if (std::isfinite(bounds.lo) && std::isfinite(bounds.hi)) {
      for (int i = 0; i <= 16; ++i) grid.push_back(bounds.lo + (bounds.hi - bounds.lo) * i / 16);
    } else {
      std::vector<double> mags;
      for (int k = -8; k <= 12; ++k) mags.push_back(std::pow(10.0, k / 4.0));
      if (!std::isfinite(bounds.lo))
        for (auto m = mags.rbegin(); m != mags.rend(); ++m) grid.push_back(-*m);
      const double base = std::isfinite(bounds.lo) ? bounds.lo : 0.0;
      grid.push_back(base);
      for (double m : mags) grid.push_back(base + m);
    }
    std::vector<double> v(static_cast<std::size_t>(N));
    auto at = [&](double c) {
      std::fill(v.begin(), v.end(), c);
      const double J = passes.forward(v);
      ++total.forward_passes;
      const double m = held_floor();
      return std::isfinite(J) && std::isfinite(m) ? m : -std::numeric_limits<double>::infinity();
    };
    std::size_t b = 0;
    double best_c = grid[0], best_m = at(grid[0]);
    for (std::size_t i = 1; i < grid.size(); ++i)
      if (const double m = at(grid[i]); m > best_m) best_m = m, best_c = grid[i], b = i;
    double lo = grid[b > 0 ? b - 1 : b], hi = grid[b + 1 < grid.size() ? b + 1 : b];
    const double g = 0.5 * (std::sqrt(5.0) - 1);
    double c1 = hi - g * (hi - lo), c2 = lo + g * (hi - lo);
    double m1 = at(c1), m2 = at(c2);
    for (int it = 0; it < 30 && hi - lo > 1e-9 * std::max(1.0, std::abs(best_c)); ++it) {
      if (m1 > best_m) best_m = m1, best_c = c1;
      if (m2 > best_m) best_m = m2, best_c = c2;
      if (m1 >= m2) {
        hi = c2, c2 = c1, m2 = m1, c1 = hi - g * (hi - lo), m1 = at(c1);
      } else {
        lo = c1, c1 = c2, m1 = m2, c2 = lo + g * (hi - lo), m2 = at(c2);
      }
    }
    if (m1 > best_m) best_m = m1, best_c = c1;
    if (m2 > best_m) best_m = m2, best_c = c2;
    return {std::vector<double>(static_cast<std::size_t>(N), best_c), best_m};
  };

  // A floor above n(0) cannot be held; "max" asks for the highest that can,
  // which is at most n(0). The rounds aim at the floor itself or, for those,
  // at n(0): where they stall, their last control holds about the highest
  // floor, a start the max-min search then refines.
  const double n0 = spec.initial.n;
  const double target = floor.n_min_max ? n0 : std::min(floor.n_min, n0);
  // A warm start (a neighbour's control and multipliers) starts the first
  // rounds from its multipliers; they are for the floor asked for.
  const std::vector<double>& warm = spec.solver.initial_guess.multipliers;
  const bool use_warm = warm.size() == M && !floor.n_min_max && target == floor.n_min;
  const double warm_rho = spec.solver.initial_guess.penalty.value_or(kFloorStartRho);
  bool held = augmented(target, use_warm ? &warm : nullptr, use_warm ? warm_rho : kFloorStartRho);
  // A breakdown of an inner solve in the final coordinates leaves the last
  // sound round's control to refine; under the corner guard the attempt ends.
  if (broke && corner_guard == CornerGuard::off && !total.history.empty()) broke = false;
  if (!held && !cancelled && !broke) {
    if (!closest.empty()) u = closest;
    // The max-min search starts from the better of the rounds' closest
    // control and the best constant one.
    auto [constant_u, constant_held] = constant_start();
    passes.forward(u);
    ++total.forward_passes;
    if (constant_held > held_floor()) u = std::move(constant_u);
    max_min();
    if (broke && corner_guard == CornerGuard::off) broke = false;  // its best control stands
    // The search found a control that holds the floor the rounds did not:
    // they start again from it, where the floor is held.
    if (holdable && !cancelled && !broke && violation(floor.n_min) <= kFloorFeasible) {
      const std::vector<double> holding = u;
      held = augmented(floor.n_min, nullptr, kFloorStartRho);
      if (!held && !cancelled && !broke) u = holding;
    }
  }
  holdable = holdable && held;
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
  rep.max_violation = floor.n_min_max ? 0.0 : violation(floor.n_min);
  rep.feasible = floor.n_min_max || (holdable && rep.max_violation <= kFloorFeasible);
  rep.multipliers = mu_n;
  if (has_x) rep.x_multipliers = mu_x;
  double comp = 0, price = 0;
  for (std::size_t j = 1; j < M; ++j) {
    comp = std::max(comp, mu_n[j] * std::abs(c_n(j, floor.n_min)));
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
  rep.penalty = penalty;
  // Converged only where the floor's KKT conditions hold; the max-min
  // search is never claimed converged (it has no test of optimality).
  if (status == SolveStatus::tolerance && holdable && rep.kkt_residual > kFloorKkt)
    status = SolveStatus::iterations;
  total.status = status;
  total.u = std::move(u);
  return out;
}

}  // namespace otoc::detail
