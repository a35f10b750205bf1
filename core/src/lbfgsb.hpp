// Method lbfgsb: bound-constrained L-BFGS on the exact gradient of the
// discretised J (exact_gradient.hpp), generic over the problem type.
//
// The quasi-Newton parts are LBFGSpp's (Debian liblbfgspp-dev): its
// compact limited-memory BFGS matrix, generalised Cauchy point and subspace
// minimisation (the line search is below). Only the outer loop of its
// LBFGSBSolver::minimize is written out here, its steps in its order, so
// that every iterate can be reported and checked (Theta, the corner guard, J
// never decreasing), and cancel and the evaluation budget can stop it
// between any two passes. Two departures, both measured: the gradient is
// formed only at accepted points (the search needs f alone), in one reverse
// sweep with the costate; and the subspace step is projected (max_submin 0).
//
// L-BFGS-B minimises f = -J over u itself: the bounds are exactly the control
// set (control_bounds: [-u_max, u_max], +-infinity for propaganda, [0, inf)
// for awareness), so a returned control is admissible bit for bit. The first
// direction is scaled to unit L2 norm over time (sum_i dt d_i^2 = 1), which
// makes the first trial independent of the grid; afterwards L-BFGS scales
// itself (Hessian estimate theta I, theta = y'y / s'y).
#pragma once

#include <LBFGSpp/BFGSMat.h>
#include <LBFGSpp/Cauchy.h>
#include <LBFGSpp/Param.h>
#include <LBFGSpp/SubspaceMin.h>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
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

// LBFGSBSolver's max_step_size: the largest step along d staying in [lb, ub].
inline double max_step_size(const Vector& x, const Vector& d, const Vector& lb, const Vector& ub) {
  double step = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    if (d[i] > 0)
      step = std::min(step, (ub[i] - x[i]) / d[i]);
    else if (d[i] < 0)
      step = std::min(step, (lb[i] - x[i]) / d[i]);
  }
  return step;
}
// The line search: Armijo backtracking from the quasi-Newton step (step 1,
// or the largest inside the bounds), each cut by safeguarded quadratic
// interpolation to [0.1, 0.5] of the step; the trial is clamped onto
// [lb, ub] (xp + step d may round past a bound by an ulp), and sufficient
// decrease is judged on the step actually taken, f <= f0 + ftol g'(x - xp).
// Only f is evaluated here: the gradient is needed at the accepted point
// alone, so the caller forms it after the search (it was formed at every
// trial, a third of fig5b's passes). Letting the step run past the first
// bound (a projected search) was measured too: identical on the unbounded
// presets, and on fig5b (u >= 0) it ended at 10.2474742 instead of 10.2475073.
// LBFGSpp's More-Thuente search was measured first: on the cheap-control
// presets J is far from quadratic along a direction, its cubic steps collapse
// to a tiny fraction of the rejected one and it spends 5-12 evaluations
// re-growing them (fig4b: 185 passes to Algorithm 1's J against 214).
template <class F>
void backtracking_search(F& f, double& fx, Vector& x, double& step, const Vector& drt,
                         const Vector& xp, const Vector& gradp, const Vector& lb, const Vector& ub,
                         const LBFGSpp::LBFGSBParam<double>& p) {
  const double f0 = fx, dg0 = gradp.dot(drt);
  if (!(dg0 < 0)) throw std::logic_error("the direction does not raise J");
  for (int trial = 0; trial < p.max_linesearch; ++trial) {
    x.noalias() = (xp + step * drt).cwiseMax(lb).cwiseMin(ub);
    const double dg = gradp.dot(x - xp);
    if (dg < 0) {
      fx = f(x);
      if (fx <= f0 + p.ftol * dg) return;
    } else {
      fx = std::numeric_limits<double>::infinity();  // not a descent step: cut without a pass
    }
    // The minimiser of the quadratic through f0, dg0 and f(step).
    const double curvature = fx - f0 - dg0 * step;
    const double q = std::isfinite(curvature) && curvature > 0
                         ? -dg0 * step * step / (2 * curvature)
                         : 0.1 * step;
    step = std::clamp(q, 0.1 * step, 0.5 * step);
    if (step < p.min_step) break;
  }
  throw std::runtime_error("the line search found no sufficient increase of J");
}

}  // namespace lbfgsb_detail

// Runs L-BFGS-B from u0 (admissible). On return `passes` holds the forward
// and backward (costate) pass of the returned control, as after climb().
template <class Problem>
MethodOutcome lbfgsb(Passes<Problem>& passes, const ProblemSpec& spec, std::vector<double> u0,
                     const SolveHooks& hooks, CornerGuard corner_guard) {
  using lbfgsb_detail::Vector;
  using State = typename Problem::State;
  const long N = passes.intervals();
  const double dt = passes.dt();
  const int K = spec.solver.iterations;
  const LbfgsbOptions& opt = spec.solver.lbfgsb;
  const ControlBounds bounds = control_bounds(spec.problem, spec.u_max);
  const Vector lb = Vector::Constant(N, bounds.lo), ub = Vector::Constant(N, bounds.hi);

  LBFGSpp::LBFGSBParam<double> param;  // the line search reads ftol, wolfe, steps, max_linesearch
  param.m = opt.memory;
  // The subspace step is the unconstrained quasi-Newton step on the free
  // variables projected onto the bounds (SubspaceMin's fallback, Morales and
  // Nocedal's variant of L-BFGS-B) instead of up to 10 rounds of its
  // primal-dual active-set iteration: measured on u >= 0 (fig5a, fig5b) those
  // rounds cost 4.4M instructions an iteration, about two forward passes, and
  // they steer worse: Algorithm 1's J in 91/31 evaluations against 128/91,
  // fig5b converging to 10.2475473 against 10.2475073. Identical on the
  // unbounded presets (no bound is ever active there).
  param.max_submin = 0;
  LBFGSpp::BFGSMat<double, true> bfgs;
  // Propaganda's control has no bounds: the Cauchy point and the subspace
  // step then come to the L-BFGS step -H g (in exact arithmetic), which the
  // two-loop recursion forms in O(mN) without the compact matrix's products
  // and its factorisation at every correction, some 30% of fig4b's solve.
  const bool unbounded = std::isinf(bounds.lo) && std::isinf(bounds.hi);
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
  // The accepted iterate's half-grid while trials overwrite the passes' one.
  std::vector<State> kept(2 * N + 1);
  // The RK4 stages of the last forward pass, for its exact gradient.
  std::vector<State> stages(6 * N);

  Vector x = Eigen::Map<const Vector>(u0.data(), N).cwiseMax(lb).cwiseMin(ub);
  Vector grad(N);  // of f = -J
  double fx = 0;
  // The accepted iterate's f, above which an infeasible trial reports.
  double f_accepted = 0;
  Vector gradp(N), xp(N);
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
  const Interrupt stop{&hooks.cancel_requested};
  auto f = [&](const Vector& xt) -> double {
    if (out.forward_passes > 0 && cancel_requested(hooks)) throw CancelRequested{};
    if (out.forward_passes >= opt.max_evaluations) throw lbfgsb_detail::Budget{};
    // After the first evaluation the pass itself polls the cancel too; the
    // line search's CancelRequested handler then restores the iterate.
    const double J = passes.forward_keeping_stages(std::span<const double>(xt.data(), N), stages,
                                                   out.forward_passes > 0 ? stop : Interrupt{});
    ++out.forward_passes;
    feasible = std::isfinite(J);
    if (!feasible) return f_accepted + std::max(1.0, std::abs(f_accepted));
    if (-J < best.f) best.f = -J, best.x = xt;
    return -J;
  };
  // The exact gradient at x, along the forward pass `passes` holds (x's),
  // and in the same reverse sweep x's costate (for Theta, see costate()).
  auto gradient = [&] {
    exact_gradient(passes, std::span<const double>(x.data(), N), g, &passes.costate_storage(),
                   &stages);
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
      if (corner_guard == CornerGuard::on && passes.margin() < kCornerMargin) {
        why = "the trajectory came within 1e-13 of a corner of the state box";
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
  } catch (const lbfgsb_detail::Budget&) {  // max_evaluations = 0 is rejected by validation
  }
  if (feasible) gradient();
  if (out.gradient_passes == 0) {
    out.status = SolveStatus::breakdown;
    out.breakdown = "the initial control drives the state out of the open interval (0, 1)";
    out.u = std::move(u0);
    return out;
  }

  Vector xcp(N), vecc;
  std::vector<int> newact_set, fv_set;
  Vector drt(N);
  double f_previous = fx;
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
    const double J = -fx, J_previous = -f_previous;
    if (gradient_norm() <= opt.gradient_tolerance ||
        std::abs(*theta) <= spec.solver.theta_tolerance ||
        (k > 0 && J - J_previous <= opt.f_tolerance * std::max(1.0, std::abs(J))))
      return finish(SolveStatus::tolerance, record);
    if (cancel_requested(hooks)) return finish(SolveStatus::cancelled, record);

    // A failed line search is retried once from the projected steepest
    // ascent with the memory cleared (noise in J can spoil the corrections);
    // only a second failure stalls.
    bool stalled = false;
    double step = 0;
    long evaluations_before = 0;
    for (bool retry = false;; retry = true) {
      // The direction: LBFGSBSolver::minimize's, the Cauchy point's while the
      // memory is empty; without bounds, the L-BFGS step.
      if (unbounded) {
        if (two_loop.num_corrections() == 0) {
          drt = -grad;
          const double norm = std::sqrt(dt) * drt.norm();
          if (norm > 0) drt /= norm;
        } else {
          two_loop.apply_Hv(grad, -1.0, drt);
        }
      } else {
        LBFGSpp::Cauchy<double>::get_cauchy_point(bfgs, x, grad, lb, ub, xcp, vecc, newact_set,
                                                  fv_set);
        if (bfgs.num_corrections() == 0) {
          // The Cauchy point's direction, scaled to unit L2 norm over time.
          drt.noalias() = xcp - x;
          const double norm = std::sqrt(dt) * drt.norm();
          if (norm > 0) drt /= norm;
        } else {
          LBFGSpp::SubspaceMin<double>::subspace_minimize(
              bfgs, x, xcp, grad, lb, ub, vecc, newact_set, fv_set, param.max_submin, drt);
        }
      }

      xp = x, gradp = grad, f_previous = fx;
      f_accepted = fx;
      std::swap(kept, passes.half_grid_storage());  // the trials overwrite the other buffer
      evaluations_before = out.forward_passes;
      best.f = std::numeric_limits<double>::infinity();
      step = std::min(1.0, lbfgsb_detail::max_step_size(x, drt, lb, ub));
      auto restore = [&] {
        x = xp, grad = gradp, fx = f_previous;
        g.assign(gradp.data(), gradp.data() + N);
        for (double& v : g) v = -v;
        std::swap(kept, passes.half_grid_storage());
      };
      bool failed = false;
      try {
        lbfgsb_detail::backtracking_search(f, fx, x, step, drt, xp, gradp, lb, ub, param);
        gradient();
      } catch (const CancelRequested&) {
        restore();
        return finish(SolveStatus::cancelled, record);
      } catch (const lbfgsb_detail::Budget&) {
        restore();
        return finish(SolveStatus::iterations, record);
      } catch (const std::exception&) {  // LBFGSpp: no descent, or the line search gave up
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
      // The line search may also end at its largest step without sufficient
      // decrease; J must never fall, so only a gain counts as a step.
      if (failed || !(fx < f_previous) || !std::isfinite(fx)) {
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
