// Uncontrolled or fixed-control dynamics for simulation and for the
// after-horizon continuation of a solve.
#pragma once

#include <span>

#include "otoc/result.hpp"
#include "otoc/spec.hpp"

namespace otoc::detail {

// Integrates the model from `initial` on the grid t0 + i*dt, i = 0..N, by RK4
// at dt/2. (x, n) evolve in logit coordinates, xi = ln(x/(1-x)), where the
// replicator equation reads xi' = g/epsilon and never rounds onto a corner of
// the box, so runs near the heteroclinic cycle keep cycling. `control`, if
// non-empty, holds one value per interval entering as in control->problem.
// Throws InvalidSpec when a fixed control drives o out of (0, 1).
Trajectory integrate_model(ModelKind model, const Game& game, const InitialState& initial,
                           double t0, double dt, long intervals, const FixedControl* control);

// The same from a state given as (logit x, logit n, o), for continuing a
// logit-coordinate solve without rounding its end state through (0, 1).
struct LogitState {
  double xi, eta, o;
};
Trajectory integrate_model(ModelKind model, const Game& game, const LogitState& initial, double t0,
                           double dt, long intervals, const FixedControl* control);

}  // namespace otoc::detail
