// Method lbfgsb: bound-constrained L-BFGS on the exact gradient of the
// discretised J (exact_gradient.hpp), generic over the problem type.
//
// The algorithm is L-BFGS-B as published (Byrd, Lu, Nocedal, Zhu 1995, with
// Morales and Nocedal's 2011 subspace step): the compact limited-memory BFGS
// matrix and the generalised Cauchy point are LBFGSpp's (Debian
// liblbfgspp-dev); the subspace step, the line search and the outer loop are
// written out here, so that every iterate can be reported and checked (Theta,
// the corner guard, J never decreasing), and cancel and the evaluation budget
// can stop it between any two passes. docs/solvers.md says why each part is
// as it is, with the measurements.
//
// L-BFGS-B minimises f = -J over u itself, inside the box [lb, ub] per
// interval (control_bounds: [-u_max, u_max], +-infinity for propaganda,
// [0, inf) for awareness; nothing below assumes the bounds are the same on
// every interval), so every trial and every returned control is admissible
// bit for bit. While the memory is empty (the first iteration, and after it
// is cleared) the step is scaled to unit L2 norm over time (sum_i dt d_i^2 =
// 1), which makes the first trial independent of the grid; afterwards L-BFGS
// scales itself (Hessian estimate theta I, theta = y'y / s'y).
#pragma once

#include <LBFGSpp/BFGSMat.h>
#include <LBFGSpp/Cauchy.h>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "exact_gradient.hpp"
#include "hill_climb.hpp"

namespace otoc::detail {

namespace lbfgsb_detail {
// Why an evaluation refused to run: the line search is abandoned.
struct Budget {};
using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;
using IndexSet = std::vector<int>;

// The line search's constants: sufficient decrease f <= f0 + kArmijo g'(x - x0)
// (L-BFGS-B's usual 1e-4); at most kMaxTrials backtracking trials, each cut
// to [0.1, 0.5] of the step, none below kMinStep; at most kMaxExtrapolations
// growing ones, each kGrowth times the last (2, 3, 4 and 8 were measured on
// 47 bounded and unbounded problems, docs/solvers.md: total passes within 9%
// of each other, 3 the fewest).
inline constexpr double kArmijo = 1e-4;
inline constexpr int kMaxTrials = 20;
inline constexpr double kMinStep = 1e-20;
// f's rounding, relative (AddedTerm::judge_by_slope): the forward pass sums
// 2N RK4 steps' quadrature in double.
inline constexpr double kRoundingBand = 1e-13;
// The approximate Wolfe conditions' sigma and delta (Hager and Zhang 2005).
inline constexpr double kSlopeSigma = 0.9, kSlopeDelta = 0.1;
inline constexpr int kMaxExtrapolations = 10;
inline constexpr double kGrowth = 3;

// Coordinates "auto" abandons a plain attempt of lbfgsb (and solves in logit
// coordinates) once a trajectory comes within this of a corner, far earlier
// than Algorithm 1's kCornerMargin: there 1 - x keeps fewer than 8 digits,
// the J differences that the line search and the f_tolerance test compare
// (down to 1e-13 of J) drown in J's rounding (solve.cpp checks J in extended
// precision from the same 1e-8), and the search climbs that noise instead of
// J. An awareness case whose x comes within 7e-12 of 1 stalled so at
// gradient_norm 2e-2 in plain coordinates; in logit coordinates it converges
// to a KKT point whose J agrees with the plain scheme's J, evaluated in
// extended precision, to 7e-10.
inline constexpr double kLbfgsbCornerMargin = 1e-8;

// The largest step along d from x staying in [lb, ub] (infinity if none binds).
inline double max_step_size(const Vector& x, const Vector& d, const Vector& lb, const Vector& ub) {
  double step = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    if (d[i] > 0)
      step = std::min(step, (ub[i] - x[i]) / d[i]);
    else if (d[i] < 0)
      step = std::min(step, (lb[i] - x[i]) / d[i]);
  }
  return std::max(step, 0.0);
}

// The subspace step of L-BFGS-B from the generalised Cauchy point xcp
// (Byrd et al. 1995, section 5.1, the direct primal method; Morales and
// Nocedal 2011): the minimiser of the quadratic model over the variables
// free at xcp, the others held where xcp has them, projected onto the box;
// if the projection bent it into a direction that no longer descends, the
// step is instead the segment from xcp towards that minimiser, truncated at
// the first bound it meets. Returns d = x_bar - x, with x + d in the box.
// (LBFGSpp's SubspaceMin returns the unprojected minimiser in that case,
// which leaves the box, so that the search along it ends at the first bound
// it meets; its optional active-set rounds, measured before, cost about two
// forward passes an iteration on u >= 0 and steered worse.) `truncated`, if
// given, says which of the two it took.
inline void subspace_step(const LBFGSpp::BFGSMat<double, true>& bfgs, const Vector& x,
                          const Vector& xcp, const Vector& g, const Vector& lb, const Vector& ub,
                          const Vector& Wd, const IndexSet& newact, const IndexSet& free, Vector& d,
                          bool* truncated = nullptr) {
  if (truncated) *truncated = false;
  d.noalias() = xcp - x;
  const int nfree = static_cast<int>(free.size());
  if (nfree == 0) return;
  // y = -(B_FF)^-1 (F'g + F'B A A'(xcp - x)): the step from x on the free variables.
  const Matrix WF = bfgs.Wb(free);
  Vector c(nfree);
  bfgs.compute_FtBAb(WF, free, newact, Wd, d, c);
  for (int i = 0; i < nfree; ++i) c[i] += g[free[i]];
  Vector y(nfree);
  bfgs.solve_PtBP(WF, -c, y);
  bool projected = false;
  Vector xbar = xcp;
  for (int i = 0; i < nfree; ++i) {
    const int k = free[i];
    const double v = x[k] + y[i];
    xbar[k] = std::clamp(v, lb[k], ub[k]);
    projected |= xbar[k] != v;
  }
  if (!projected || g.dot(xbar - x) < 0) {
    d.noalias() = xbar - x;
    return;
  }
  if (truncated) *truncated = true;
  // Truncated: xcp + alpha (x + y - xcp) with the largest alpha <= 1 in the box.
  double alpha = 1;
  int hit = -1;
  for (int i = 0; i < nfree; ++i) {
    const int k = free[i];
    const double dk = x[k] + y[i] - xcp[k];
    const double room = dk > 0 ? ub[k] - xcp[k] : dk < 0 ? lb[k] - xcp[k] : 0;
    if (dk != 0 && room / dk < alpha) alpha = std::max(0.0, room / dk), hit = i;
  }
  xbar = xcp;
  for (int i = 0; i < nfree; ++i) {
    const int k = free[i];
    xbar[k] = std::clamp(xcp[k] + alpha * (x[k] + y[i] - xcp[k]), lb[k], ub[k]);
  }
  if (hit >= 0) {  // the variable that stopped the segment sits on its bound exactly
    const int k = free[hit];
    xbar[k] = x[k] + y[hit] > xcp[k] ? ub[k] : lb[k];
  }
  d.noalias() = xbar - x;
}

}  // namespace lbfgsb_detail

// What lbfgsb maximises besides J: objective_weight J + A(y_0, ..., y_2N), A
// a function of the half-grid states (a floor's augmented-Lagrangian term).
// value() returns A and writes dA/dy_j into its second argument. Without
// it, J alone, as the paper's problem.
template <class State>
struct AddedTerm {
  double objective_weight = 1;
  std::function<double(const std::vector<State>&, std::vector<State>&)> value;
  // Where f's differences along a step have fallen to its rounding, Armijo's
  // test judges noise: then a trial whose f is within kRoundingBand of the
  // start is judged by its slope instead (Hager and Zhang's approximate
  // Wolfe conditions), at a backward pass per such trial. A floor's rounds
  // need it: their stationarity must reach 1e-6 at penalties whose
  // curvature makes every gain of f sink below J's rounding first.
  bool judge_by_slope = false;
};

// Runs L-BFGS-B from u0 (admissible). On return `passes` holds the forward
// and backward (costate) pass of the returned control, as after climb().
// With `added`, the J of the history and the gradient are those of the sum.
template <class Problem>
MethodOutcome lbfgsb(Passes<Problem>& passes, const ProblemSpec& spec, std::vector<double> u0,
                     const SolveHooks& hooks, CornerGuard corner_guard,
                     const AddedTerm<typename Problem::State>* added = nullptr) {
  using namespace lbfgsb_detail;
  using State = typename Problem::State;
  const long N = passes.intervals();
  const double dt = passes.dt();
  const int K = spec.solver.iterations;
  const LbfgsbOptions& opt = spec.solver.lbfgsb;
  const ControlBounds bounds = control_bounds(spec.problem, spec.u_max);
  const Vector lb = Vector::Constant(N, bounds.lo), ub = Vector::Constant(N, bounds.hi);

  LBFGSpp::BFGSMat<double, true> bfgs;
  // Propaganda's control has no bounds: the Cauchy point and the subspace
  // step then come to the L-BFGS step -H g (in exact arithmetic), which the
  // two-loop recursion forms in O(mN) without the compact matrix's products
  // and its factorisation at every correction, some 30% of fig4b's solve.
  const bool unbounded = (lb.array() == -std::numeric_limits<double>::infinity()).all() &&
                         (ub.array() == std::numeric_limits<double>::infinity()).all();
  LBFGSpp::BFGSMat<double, false> two_loop;
  auto reset_memory = [&] {
    if (unbounded)
      two_loop.reset(static_cast<int>(N), opt.memory);
    else
      bfgs.reset(static_cast<int>(N), opt.memory);
  };
  auto corrections = [&] {
    return unbounded ? two_loop.num_corrections() : bfgs.num_corrections();
  };
  reset_memory();

  MethodOutcome out;
  std::vector<double> u_star(N);
  std::vector<double> g(N);  // dJ/du of the last evaluation
  // The accepted iterate's half-grid and costate while a line search's
  // trials overwrite the passes' own (swapped in and out, never copied).
  std::vector<State> kept(2 * N + 1), kept_costate(N + 1);
  // The RK4 stages of the last forward pass, for its exact gradient.
  std::vector<State> stages(6 * N);
  // An extrapolating search's last accepted trial, while it tries a longer
  // step (allocated when a search first extrapolates).
  std::vector<State> spare_half, spare_stages;

  Vector x = Eigen::Map<const Vector>(u0.data(), N).cwiseMax(lb).cwiseMin(ub);
  Vector grad(N);  // of f = -J
  double fx = 0;
  // The accepted iterate's f, above which an infeasible trial reports.
  double f_accepted = 0;
  Vector gradp(N), xp(N);
  double f_previous = 0;  // xp's
  // The lowest f among a line search's trials: when roughness in J (near the
  // corners of the state box, plain coordinates) keeps the search from
  // meeting its condition, a trial that raised J is still a step.
  struct {
    double f;
    Vector x;
  } best{std::numeric_limits<double>::infinity(), {}};

  // One evaluation: J by a forward pass (x is inside the bounds). An
  // infeasible trial reports f above the current iterate's, so the line
  // search shrinks its step.
  bool feasible = false;
  std::vector<State> added_gradient(added ? 2 * N + 1 : 0);
  const Interrupt stop{&hooks.cancel_requested};
  auto f = [&](const Vector& xt) -> double {
    if (out.forward_passes > 0 && cancel_requested(hooks)) throw CancelRequested{};
    if (out.forward_passes >= opt.max_evaluations) throw Budget{};
    // After the first evaluation the pass itself polls the cancel too; the
    // line search's CancelRequested handler then restores the iterate.
    const double J = passes.forward_keeping_stages(std::span<const double>(xt.data(), N), stages,
                                                   out.forward_passes > 0 ? stop : Interrupt{});
    ++out.forward_passes;
    feasible = std::isfinite(J);
    if (!feasible) return f_accepted + std::max(1.0, std::abs(f_accepted));
    const double total =
        added ? added->objective_weight * J + added->value(passes.half_grid(), added_gradient) : J;
    if (-total < best.f) best.f = -total, best.x = xt;
    return -total;
  };
  // The exact gradient at x, along the forward pass `passes` holds (x's),
  // and in the same reverse sweep x's costate (for Theta, see costate()).
  auto gradient = [&] {
    StateTerms<State> terms;
    if (added) {
      added->value(passes.half_grid(), added_gradient);  // at x's pass, not the last trial's
      terms = {&added_gradient, added->objective_weight};
    }
    exact_gradient(passes, std::span<const double>(x.data(), N), g, &passes.costate_storage(),
                   &stages, terms);
    ++out.gradient_passes, ++out.backward_passes;
    for (long i = 0; i < N; ++i) grad[i] = -g[i];
  };
  auto gradient_norm = [&] {
    return projected_gradient_norm(std::span<const double>(x.data(), N), g, bounds, dt);
  };
  // The iterate x: Theta (the paper's measure, reported beside the gradient)
  // from its costate, or a breakdown.
  std::string why;
  auto costate = [&](int k) -> std::optional<double> {
    if constexpr (!Problem::logit) {
      if (corner_guard == CornerGuard::on && passes.margin() < kLbfgsbCornerMargin) {
        why =
            "the trajectory came within 1e-8 of a corner of the state box, where the plain J "
            "keeps too few digits for lbfgsb";
        return std::nullopt;
      }
    }
    // gradient() integrated x's costate with x's gradient.
    const double theta = passes.direction(std::span<const double>(x.data(), N), u_star);
    if (!std::isfinite(theta)) {
      why = std::string("the costate overflows in ") + (Problem::logit ? "logit" : "plain") +
            " coordinates at iteration " + std::to_string(k);
      return std::nullopt;
    }
    return theta;
  };
  auto finish = [&](SolveStatus status, IterationRecord record) {
    out.status = status;
    out.history.push_back(record);
    if (hooks.on_iteration) hooks.on_iteration(record);
    out.u.assign(x.data(), x.data() + N);
    out.gradient = g;
    return out;
  };

  try {
    fx = f(x);
  } catch (const Budget&) {  // max_evaluations = 0 is rejected by validation
  }
  if (feasible) {
    report_initial_states(passes, hooks);
    gradient();
  }
  if (out.gradient_passes == 0) {
    out.status = SolveStatus::breakdown;
    out.breakdown = "the initial control drives the state out of the open interval (0, 1)";
    out.u = std::move(u0);
    return out;
  }

  // The line search from xp along d, f alone at each trial: Armijo
  // backtracking from the step `step` (1, or the largest inside the box),
  // each cut by safeguarded quadratic interpolation to [0.1, 0.5] of the
  // step; the trial is clamped onto [lb, ub] (xp + step d may round past a
  // bound by an ulp), and sufficient decrease is judged on the step actually
  // taken, f <= f0 + kArmijo g'(x - xp). Leaves x, fx at the accepted trial,
  // whose pass `passes` holds; throws if none is found.
  const bool slope_judged = added && added->judge_by_slope;
  bool judged_by_slope = false;  // the last line search accepted its step by slope
  auto backtrack = [&](double& step, const Vector& d) {
    const double f0 = fx, dg0 = gradp.dot(d);
    if (!(dg0 < 0)) throw std::logic_error("the direction does not raise J");
    for (int trial = 0; trial < kMaxTrials; ++trial) {
      x.noalias() = (xp + step * d).cwiseMax(lb).cwiseMin(ub);
      const double dg = gradp.dot(x - xp);
      if (dg < 0) {
        fx = f(x);
        if (fx <= f0 + kArmijo * dg) return trial;
        if (slope_judged && fx <= f0 + kRoundingBand * std::max(1.0, std::abs(f0))) {
          gradient();
          const double slope = grad.dot(x - xp);
          if (slope >= kSlopeSigma * dg && slope <= (2 * kSlopeDelta - 1) * dg) {
            judged_by_slope = true;
            return trial;
          }
        }
      } else {
        fx = std::numeric_limits<double>::infinity();  // not a descent step: cut without a pass
      }
      // The minimiser of the quadratic through f0, dg0 and f(step).
      const double curvature = fx - f0 - dg0 * step;
      const double q = std::isfinite(curvature) && curvature > 0
                           ? -dg0 * step * step / (2 * curvature)
                           : 0.1 * step;
      step = std::clamp(q, 0.1 * step, 0.5 * step);
      if (step < kMinStep) break;
    }
    throw std::runtime_error("the line search found no sufficient increase of J");
  };
  // A first trial accepted at once may be far short of the best step along
  // d: where J curves upwards along d (f concave, as on bound-heavy problems
  // with cheap control, where J gains faster than linearly as controls move
  // onto their bounds), the slope at the step is steeper than at its start,
  // s'y < 0, and the correction cannot be used; with the memory frozen,
  // every later step is as short (an incentive problem crawled through 1,000
  // iterations so, 2% below its optimum). There the step grows by kGrowth
  // along the projected path P(xp + step d), which runs on past the bounds
  // it meets (each trial in the box), and a longer trial is kept only if it
  // raises J further and passes the Armijo test; f alone at each trial, and
  // x's gradient once, for the last kept. Needs the gradient at the
  // accepted step; leaves x, fx, the gradient and the passes at the last
  // trial kept.
  auto extrapolate = [&](double& step, const Vector& d) {
    if (!(grad.dot(d) < gradp.dot(d))) return;  // J does not curve upwards along d
    bool moved = false;
    for (int e = 0; e < kMaxExtrapolations; ++e) {
      if (out.forward_passes >= opt.max_evaluations) break;  // the step stands
      const double next = kGrowth * step;
      const Vector x_step = x;
      const double f_step = fx;
      x.noalias() = (xp + next * d).cwiseMax(lb).cwiseMin(ub);
      if (x == x_step) break;  // every component has reached a bound
      // The trial overwrites the spare buffers; the kept step's stay aside.
      spare_half.resize(2 * N + 1), spare_stages.resize(6 * N);
      std::swap(spare_half, passes.half_grid_storage());
      std::swap(spare_stages, stages);
      auto keep_step = [&] {
        std::swap(spare_half, passes.half_grid_storage());
        std::swap(spare_stages, stages);
        x = x_step, fx = f_step;
      };
      try {
        fx = f(x);
      } catch (...) {
        keep_step();
        throw;
      }
      if (!(fx < f_step) || !(fx <= f_previous + kArmijo * gradp.dot(x - xp))) {
        keep_step();
        break;
      }
      moved = true;
      step = next;
    }
    if (moved) gradient();
  };

  Vector xcp(N), vecc, drt(N), scaled(N);
  IndexSet newact_set, fv_set;
  // Set when the f_tolerance test passed while the gradient had not
  // settled: the memory was cleared, and the next iteration is judged again.
  bool restarted = false;
  for (int k = 0;; ++k) {
    const auto theta = costate(k);
    if (!theta) {
      // As in climb(): the last sound iterate stands (a breakdown at k = 0 has none).
      out.status = SolveStatus::breakdown;
      out.breakdown = why;
      if (corner_guard == CornerGuard::off && !out.history.empty()) {
        x = xp, g.assign(gradp.data(), gradp.data() + N);
        for (double& v : g) v = -v;
        const std::span<const double> ux(x.data(), N);
        passes.forward(ux);
        passes.backward(ux);
        ++out.forward_passes, ++out.backward_passes;
        out.history.back().step.reset();
        out.history.back().backtracks = 0;
        out.u.assign(x.data(), x.data() + N);
        out.gradient = g;
      }
      return out;
    }
    IterationRecord record{k, -fx, *theta, std::nullopt, 0};
    if (k == K) return finish(SolveStatus::iterations, record);
    // The tests. gradient_tolerance is lbfgsb's own measure; the relative
    // gain of the last iteration (f_tolerance) and Theta (theta_tolerance)
    // can fall while an ordinary step still raises J (a step cut short by
    // the line search, a variable held just off its bound), so they stop the
    // solve only once gradient_norm agrees (kLbfgsbSettledGradient, the
    // verdict's own line). Otherwise the memory is cleared and the next step
    // starts from the Cauchy point; if that step too gains less than
    // f_tolerance, no step gains and the line search has stalled.
    const double J = -fx, J_previous = -f_previous;
    const double gn = gradient_norm();
    if (gn <= opt.gradient_tolerance) return finish(SolveStatus::tolerance, record);
    const bool flat =
        k > 0 && !judged_by_slope && J - J_previous <= opt.f_tolerance * std::max(1.0, std::abs(J));
    if (gn <= kLbfgsbSettledGradient && (flat || std::abs(*theta) <= spec.solver.theta_tolerance))
      return finish(SolveStatus::tolerance, record);
    if (flat) {
      if (restarted) return finish(SolveStatus::line_search_stalled, record);
      restarted = true;
      reset_memory();
    } else {
      restarted = false;
    }
    if (cancel_requested(hooks)) return finish(SolveStatus::cancelled, record);

    // A failed line search is retried once from the projected steepest
    // ascent with the memory cleared (noise in J can spoil the corrections);
    // only a second failure stalls.
    bool stalled = false;
    double step = 0;
    long evaluations_before = 0;
    for (bool retry = false;; retry = true) {
      // The direction: without bounds, the L-BFGS step (steepest ascent
      // scaled to unit L2 norm over time while the memory is empty); with
      // bounds, the Cauchy point's while the memory is empty, then the
      // subspace step from the Cauchy point.
      if (unbounded) {
        if (two_loop.num_corrections() == 0) {
          drt = -grad;
          const double norm = std::sqrt(dt) * drt.norm();
          if (norm > 0) drt /= norm;
        } else {
          two_loop.apply_Hv(grad, -1.0, drt);
        }
      } else if (bfgs.num_corrections() == 0) {
        // The generalised Cauchy point of the model theta0/2 |s|^2 + g's,
        // theta0 = sqrt(sum_i dt g_i^2) over the components free to move:
        // the projected steepest-descent path, whose unconstrained minimiser
        // lies at unit L2 norm over time, followed to its first minimiser.
        // (The Cauchy point of the empty memory's theta0 = 1, a step of g
        // itself, scaled to that norm afterwards, is a straight line that
        // leaves the box at the first bound it meets: on incentive problems
        // with cheap control the line search stopped there, a few thousandths
        // of the way, iteration after iteration.) Model theta0 with g is
        // model 1 with g / theta0, the same path.
        double sq = 0;
        for (long i = 0; i < N; ++i)
          if (!((x[i] <= lb[i] && grad[i] > 0) || (x[i] >= ub[i] && grad[i] < 0)))
            sq += grad[i] * grad[i];
        const double theta0 = std::sqrt(dt * sq);
        scaled = grad / (theta0 > 0 ? theta0 : 1.0);
        LBFGSpp::Cauchy<double>::get_cauchy_point(bfgs, x, scaled, lb, ub, xcp, vecc, newact_set,
                                                  fv_set);
        drt.noalias() = xcp - x;
      } else {
        LBFGSpp::Cauchy<double>::get_cauchy_point(bfgs, x, grad, lb, ub, xcp, vecc, newact_set,
                                                  fv_set);
        subspace_step(bfgs, x, xcp, grad, lb, ub, vecc, newact_set, fv_set, drt);
      }

      xp = x, gradp = grad, f_previous = fx;
      f_accepted = fx;
      // The trials overwrite the other buffers.
      std::swap(kept, passes.half_grid_storage());
      std::swap(kept_costate, passes.costate_storage());
      evaluations_before = out.forward_passes;
      best.f = std::numeric_limits<double>::infinity();
      const double step_max = max_step_size(x, drt, lb, ub);
      step = std::min(1.0, step_max);
      auto restore = [&] {
        x = xp, grad = gradp, fx = f_previous;
        g.assign(gradp.data(), gradp.data() + N);
        for (double& v : g) v = -v;
        std::swap(kept, passes.half_grid_storage());
        std::swap(kept_costate, passes.costate_storage());
      };
      bool failed = false;
      try {
        judged_by_slope = false;
        const int trials = backtrack(step, drt);
        if (!judged_by_slope) gradient();
        if (trials == 0) extrapolate(step, drt);
      } catch (const CancelRequested&) {
        restore();
        return finish(SolveStatus::cancelled, record);
      } catch (const Budget&) {
        restore();
        return finish(SolveStatus::iterations, record);
      } catch (const std::exception&) {  // no descent, or the line search gave up
        if (!(best.f < f_previous)) {
          failed = true;
        } else {
          // Take the best trial: its forward pass is redone so `passes` holds it.
          x = best.x, fx = best.f;
          passes.forward_keeping_stages(std::span<const double>(x.data(), N), stages);
          ++out.forward_passes;
          gradient();
          step = (x - xp).norm() / drt.norm();
        }
      }
      // J must never fall, so only a gain counts as a step.
      if (failed || !(fx < f_previous || judged_by_slope) || !std::isfinite(fx)) {
        restore();
        if (retry || corrections() == 0) {
          stalled = true;
          break;
        }
        reset_memory();
        continue;
      }
      break;
    }
    if (stalled) return finish(SolveStatus::line_search_stalled, record);
    record.step = step;
    // Trials after the first, in the line search that succeeded.
    record.backtracks = static_cast<int>(out.forward_passes - evaluations_before - 1);
    out.history.push_back(record);
    if (hooks.on_iteration) hooks.on_iteration(record);

    const Vector vecs = x - xp, vecy = grad - gradp;
    if (vecs.dot(vecy) > std::numeric_limits<double>::epsilon() * vecy.squaredNorm()) {
      if (unbounded)
        two_loop.add_correction(vecs, vecy);
      else
        bfgs.add_correction(vecs, vecy);
    }
  }
}

}  // namespace otoc::detail
