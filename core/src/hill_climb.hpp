// Algorithm 1 (Hale et al.), generic over the problem type.
#pragma once

#include <array>
#include <chrono>
#include <cmath>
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

// Thrown by climb() when it was asked to guard a plain-coordinate solve and
// the trajectory came too close to a corner, or the costate overflowed:
// solve() then redoes the problem in logit coordinates.
struct PlainCoordinatesFailed {
  std::string reason;
};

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
  // The paper's u_0(t) = u_max sgn(x(t) - x_c), x_c = 1/(1+theta), recorded
  // along the closed-loop trajectory it produces (validation admits it for
  // the incentive problem only).
  std::vector<double> u(N);
  const double x_c = 1 / (1 + spec.game.theta);
  passes.forward_closed_loop(u, [&](long, const auto& y) {
    const double d = Problem::to_plain(y)[0] - x_c;
    return spec.u_max * static_cast<double>((d > 0) - (d < 0));
  });
  return u;
}

// Everything the iteration loop produces, before it is turned into a result.
struct ClimbOutcome {
  SolveStatus status = SolveStatus::iterations;
  std::vector<IterationRecord> history;
  std::vector<double> u;  // the last accepted control
  long forward_passes = 0, backward_passes = 0;
};

// Runs Algorithm 1; on return `passes` holds the forward and backward pass of
// the returned control.
template <class Problem>
ClimbOutcome climb(Passes<Problem>& passes, const ProblemSpec& spec, std::vector<double> u,
                   const SolveHooks& hooks, bool guard) {
  using State = typename Problem::State;
  const long N = passes.intervals();
  const int K = spec.solver.iterations;
  const ArmijoParams armijo_params{spec.solver.alpha, spec.solver.beta, spec.solver.max_backtracks};

  ClimbOutcome out;
  // Trials run kLanes at a time (see Passes::forward_trials), each into its
  // own grid. Measured on fig2a and fig5a (min of 8, real-time priority):
  // 1 lane 154/197 ms, 2 lanes 110/154, 4 lanes 90/131, 6 lanes 95/136,
  // 8 lanes 114/140: past four, speculative trials cost more than they save.
  constexpr int kLanes = 4;
  std::vector<double> u_star(N);
  std::array<std::vector<State>, kLanes> grids;
  std::array<std::vector<State>*, kLanes> grid_ptrs;
  for (int b = 0; b < kLanes; ++b) grids[b].resize(2 * N + 1), grid_ptrs[b] = &grids[b];

  double J = passes.forward(u);
  ++out.forward_passes;
  if (!std::isfinite(J) && guard)
    throw PlainCoordinatesFailed{"the initial control's trajectory rounds onto a corner"};
  if (!std::isfinite(J))
    throw InvalidSpec("/solver/initial_guess",
                      "the initial control drives the state out of the open interval (0, 1)");

  for (int k = 0;; ++k) {
    if constexpr (!Problem::logit) {
      if (guard && passes.margin() < kCornerMargin)
        throw PlainCoordinatesFailed{
            "the trajectory came within 1e-13 of a corner of the state box"};
    }
    passes.backward(u);
    ++out.backward_passes;
    const double theta = passes.direction(u, u_star);
    if (!std::isfinite(theta)) {
      if (guard) throw PlainCoordinatesFailed{"the costate overflowed"};
      throw InvalidSpec(
          "/solver/coordinates",
          std::string("the costate overflows in ") + (Problem::logit ? "logit" : "plain") +
              " coordinates at iteration " + std::to_string(k) +
              (Problem::logit ? "; shorten the horizon" : "; use \"logit\" or \"auto\""));
    }
    IterationRecord record{k, K, J, theta, std::nullopt, 0};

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
    if (hooks.cancel_requested && hooks.cancel_requested()) {
      finish(SolveStatus::cancelled);
      break;
    }

    const auto accepted = armijo_batched<kLanes>(
        J, theta, armijo_params, [&](const std::array<double, kLanes>& steps, int) {
          out.forward_passes += kLanes;
          return passes.template forward_trials<kLanes>(u, u_star, steps, grid_ptrs);
        });
    if (!accepted) {
      finish(SolveStatus::line_search_stalled);
      break;
    }

    // Take the accepted trial: its control, and its forward pass, still in its grid.
    const double step = accepted->step;
    for (long i = 0; i < N; ++i) u[i] = u[i] + step * (u_star[i] - u[i]);
    std::swap(grids[accepted->backtracks % kLanes], passes.half_grid_storage());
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
