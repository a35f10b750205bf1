// Algorithm 1 (Hale et al.), generic over the problem type.
#pragma once

#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "line_search.hpp"
#include "otoc/solver.hpp"
#include "otoc/validate.hpp"
#include "passes.hpp"

namespace otoc::detail {

// The spec's initial state in the problem's coordinates.
template <class Problem>
typename Problem::State initial_state(const ProblemSpec& s) {
  typename Problem::State y;
  y[0] = s.initial.x, y[1] = s.initial.n;
  if constexpr (Problem::nx == 3) y[2] = s.initial.o;
  return Problem::from_plain(y);
}

// Below this distance to a corner 1 - x keeps fewer than three digits.
inline constexpr double kCornerMargin = 1e-13;

// The spec's initial control u_0.
template <class Problem>
std::vector<double> initial_guess(const ProblemSpec& spec, Passes<Problem>& passes) {
  const long N = passes.intervals();
  const InitialGuess& g = spec.solver.initial_guess;
  switch (g.kind) {
    case GuessKind::zero: return std::vector<double>(N, 0.0);
    case GuessKind::constant: return std::vector<double>(N, g.value);
    case GuessKind::values: return g.values;
    case GuessKind::sign_feedback: break;
  }
  // The paper's u_0(t) = u_max sgn(x(t) - x_c), x_c = 1/(1+theta) unless the
  // guess gives its own threshold, recorded
  // along the closed-loop trajectory it produces (validation admits it for
  // the incentive problem only).
  std::vector<double> u(N);
  const double x_c = g.threshold.value_or(1 / (1 + spec.game.theta));
  passes.forward_closed_loop(u, [&](long, const auto& y) {
    const double d = Problem::to_plain(y)[0] - x_c;
    return spec.u_max * static_cast<double>((d > 0) - (d < 0));
  });
  return u;
}

// Everything a method's iteration loop produces, before it is turned into a
// result (hill_climb here, lbfgsb in lbfgsb.hpp).
struct MethodOutcome {
  SolveStatus status = SolveStatus::iterations;
  std::string breakdown;  // status == breakdown: why
  std::vector<IterationRecord> history;
  std::vector<double> u;  // the last accepted control
  // The exact gradient at u, when the method has it (lbfgsb); hill_climb
  // leaves it empty and solve() computes it once.
  std::vector<double> gradient;
  long forward_passes = 0, backward_passes = 0, gradient_passes = 0;
};

inline bool cancel_requested(const SolveHooks& hooks) {
  return hooks.cancel_requested && hooks.cancel_requested();
}

// u_0's states for SolveHooks::on_initial_states, once `passes` holds its
// forward pass: every s-th grid point, s the least that keeps within
// kPreviewPoints.
template <class Problem>
void report_initial_states(const Passes<Problem>& passes, const SolveHooks& hooks) {
  if (!hooks.on_initial_states) return;
  const long N = passes.intervals(), most = SolveHooks::kPreviewPoints - 1;
  hooks.on_initial_states(passes.states(std::max(1L, (N + most - 1) / most)));
}

// What climb() treats as a breakdown besides non-finite numbers.
enum class CornerGuard {
  off,  // plain coordinates as the paper integrates them, however close to a corner
  on,   // plain coordinates, and a trajectory within kCornerMargin of a corner breaks down
};

// Runs Algorithm 1; on return `passes` holds the forward and backward pass of
// the returned control (unless it broke down at u_0, or under CornerGuard::on,
// where the caller abandons the attempt).
template <class Problem>
MethodOutcome climb(Passes<Problem>& passes, const ProblemSpec& spec, std::vector<double> u,
                    const SolveHooks& hooks, CornerGuard corner_guard) {
  using State = typename Problem::State;
  const long N = passes.intervals();
  const int K = spec.solver.iterations;
  const ArmijoParams armijo_params{spec.solver.alpha, spec.solver.beta, spec.solver.max_backtracks};

  MethodOutcome out;
  // Trials run kLanes at a time (see Passes::forward_trials), each into its
  // own grid. Measured on fig2a and fig5a (min of 8, real-time priority):
  // 1 lane 154/197 ms, 2 lanes 110/154, 4 lanes 90/131, 6 lanes 95/136,
  // 8 lanes 114/140: past four, speculative trials cost more than they save.
  constexpr int kLanes = 4;
  std::vector<double> u_star(N);
  std::array<std::vector<State>, kLanes> grids;
  std::array<std::vector<State>*, kLanes> grid_ptrs;
  for (int b = 0; b < kLanes; ++b) grids[b].resize(2 * N + 1), grid_ptrs[b] = &grids[b];

  // A breakdown ends the climb with the last sound iterate u_{k-1}: its passes
  // are redone so that `passes` holds them again (under CornerGuard::on the
  // attempt is abandoned, so there is nothing to redo). The step from u_{k-1}
  // led to the broken u_k, so it is not kept: the last iterate has none.
  std::vector<double> u_previous;
  int accepted_lane = 0;  // the grid that holds u_{k-1}'s forward pass once u_k is taken
  auto break_down = [&](std::string why) {
    out.status = SolveStatus::breakdown;
    out.breakdown = std::move(why);
    if (corner_guard == CornerGuard::off && !out.history.empty()) {
      u = std::move(u_previous);
      passes.forward(u);
      passes.backward(u);
      ++out.forward_passes, ++out.backward_passes;
      out.history.back().step.reset();
      out.history.back().backtracks = 0;
    }
    out.u = std::move(u);
    return out;
  };

  // Every pass but a breakdown's redo polls the cancel (Interrupt). One
  // interrupted before u_0 has its J and Theta ends with no iterate, as a
  // cancel before the solve began would.
  const Interrupt stop{&hooks.cancel_requested};
  double J;
  try {
    J = passes.forward(u, stop);
  } catch (const CancelRequested&) {
    out.status = SolveStatus::cancelled;
    out.u = std::move(u);
    return out;
  }
  ++out.forward_passes;
  if (!std::isfinite(J))
    return break_down("the initial control drives the state out of the open interval (0, 1)");
  report_initial_states(passes, hooks);

  for (int k = 0;; ++k) {
    if constexpr (!Problem::logit) {
      if (corner_guard == CornerGuard::on && passes.margin() < kCornerMargin)
        return break_down("the trajectory came within 1e-13 of a corner of the state box");
    }
    try {
      passes.backward(u, stop);
    } catch (const CancelRequested&) {
      // u_k has no Theta: the climb ends with u_{k-1}, whose forward pass is
      // still in the grid the accepted trial took and whose costate the
      // interrupted pass left in place (Passes::backward). Its step led
      // to u_k, which is not kept, so the last iterate has none.
      out.status = SolveStatus::cancelled;
      if (out.history.empty()) {
        out.u = std::move(u);
        return out;
      }
      std::swap(grids[accepted_lane], passes.half_grid_storage());
      out.history.back().step.reset();
      out.history.back().backtracks = 0;
      out.u = std::move(u_previous);
      return out;
    }
    ++out.backward_passes;
    const double theta = passes.direction(u, u_star);
    if (!std::isfinite(theta))
      return break_down(std::string("the costate overflows in ") +
                        (Problem::logit ? "logit" : "plain") + " coordinates at iteration " +
                        std::to_string(k) +
                        (Problem::logit ? "; shorten the horizon" : "; use \"logit\" or \"auto\""));
    IterationRecord record{k, J, theta, std::nullopt, 0};

    auto finish = [&](SolveStatus status) {
      out.status = status;
      out.history.push_back(record);
      if (hooks.on_iteration) hooks.on_iteration(record);
    };
    if (k == K) {
      finish(SolveStatus::iterations);
      break;
    }
    if (std::abs(theta) <= spec.solver.theta_tolerance) {
      finish(SolveStatus::tolerance);
      break;
    }
    if (cancel_requested(hooks)) {
      finish(SolveStatus::cancelled);
      break;
    }

    // A line search of many batches on a fine grid can take seconds: the
    // cancel is polled again before each batch after the first, and inside
    // each batch's passes. Cancelled there, the iterate u_k ends the climb exactly as if the poll
    // above had said so (the trials ran in their own grids; `passes` still holds u_k's).
    bool cancelled = false;
    int batch = 0;
    const auto accepted = armijo_batched<kLanes>(
        J, theta, armijo_params, [&](const std::array<double, kLanes>& steps, int) {
          if (!cancelled && batch++ > 0 && hooks.cancel_requested)
            cancelled = hooks.cancel_requested();
          if (!cancelled) {
            try {
              const auto Jt =
                  passes.template forward_trials<kLanes>(u, u_star, steps, grid_ptrs, stop);
              out.forward_passes += kLanes;
              return Jt;
            } catch (const CancelRequested&) {  // the batch's J are partial: none is kept
              cancelled = true;
            }
          }
          std::array<double, kLanes> none;
          none.fill(std::numeric_limits<double>::quiet_NaN());
          return none;
        });
    if (cancelled) {
      finish(SolveStatus::cancelled);
      break;
    }
    if (!accepted) {
      finish(SolveStatus::line_search_stalled);
      break;
    }

    // Take the accepted trial: its control, and its forward pass, still in its grid.
    const double step = accepted->step;
    u_previous = u;
    for (long i = 0; i < N; ++i) u[i] = u[i] + step * (u_star[i] - u[i]);
    accepted_lane = accepted->backtracks % kLanes;
    std::swap(grids[accepted_lane], passes.half_grid_storage());
    J = accepted->J;
    record.step = accepted->step;
    record.backtracks = accepted->backtracks;
    out.history.push_back(record);
    if (hooks.on_iteration) hooks.on_iteration(record);
  }
  out.u = std::move(u);
  return out;
}

}  // namespace otoc::detail
