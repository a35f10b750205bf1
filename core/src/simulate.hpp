// Uncontrolled or fixed-control dynamics, for simulation and for the
// after-horizon continuation of a solve. They run through the solver's own
// logit-coordinate problem types and forward pass: one copy of each equation.
#pragma once

#include <span>

#include "otoc/result.hpp"
#include "otoc/spec.hpp"

namespace otoc::detail {

// A state as (logit x, logit n, o), so that a logit-coordinate solve's end
// state is continued without rounding it through (0, 1).
struct LogitState {
  double xi, eta, o;
};
LogitState logit_state(const InitialState&);

// Integrates the dynamics of `spec`'s problem (its game; for the incentive
// its control target) from `start` on the grid t0 + i*dt, i = 0..intervals,
// under the control `u`, one value per interval, or u = 0 if `u` is empty.
// (x, n) evolve in logit coordinates, where the replicator equation reads
// xi' = g/epsilon and never rounds onto a corner of the box, so runs near the
// heteroclinic cycle keep cycling. Throws InvalidSpec naming /control/values
// when the control drives the state out of its domain.
Trajectory integrate_logit(const ProblemSpec& spec, const LogitState& start, double t0, double dt,
                           long intervals, std::span<const double> u);

}  // namespace otoc::detail
