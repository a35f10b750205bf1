#include "simulate.hpp"

#include <cstdio>
#include <string>
#include <vector>

#include "otoc/solver.hpp"
#include "otoc/validate.hpp"
#include "passes.hpp"
#include "problem_types.hpp"

namespace otoc {
namespace detail {
namespace {

// The problem whose dynamics a simulation follows: its fixed control's or,
// with no control, the model's problem at u = 0 (both opinion problems have
// the same uncontrolled dynamics). Every other setting is the problem's default.
ProblemSpec problem_of(const SimulationSpec& s) {
  const ProblemKind kind = s.control                    ? s.control->problem
                           : s.model == ModelKind::game ? ProblemKind::incentive
                                                        : ProblemKind::propaganda;
  ProblemSpec p = default_spec(kind);
  p.game = s.game;
  p.initial = s.initial;
  p.horizon = s.horizon;
  p.solver.dt = s.dt;
  if (s.control) p.target = s.control->target;
  return p;
}

template <class Problem>
Trajectory integrate(const Problem& problem, const LogitState& start, double t0, double dt,
                     long intervals, std::span<const double> u) {
  static_assert(Problem::logit);
  constexpr bool opinion = Problem::nx == 3;
  typename Problem::State z0;
  z0[0] = start.xi, z0[1] = start.eta;
  if constexpr (opinion) z0[2] = start.o;
  Passes<Problem> passes(problem, z0, dt, intervals);
  if (!passes.forward_states(u)) {
    // The pass stopped at the first whole step whose state is infeasible.
    long i = 1;
    while (Problem::feasible(passes.state_at(i))) ++i;
    char at[64];
    std::snprintf(at, sizeof at, " at t = %g", t0 + static_cast<double>(i) * dt);
    throw InvalidSpec("/control/values",
                      std::string(passes.state_at(i).allFinite()
                                      ? "the control drives the opinion o out of (0, 1)"
                                      : "the control drives x or n so near 0 or 1 that its "
                                        "logit overflows") +
                          at);
  }

  const auto points = static_cast<std::size_t>(intervals + 1);
  Trajectory tr;
  tr.t.resize(points), tr.x.resize(points), tr.n.resize(points);
  if (opinion) tr.o.resize(points);
  for (long i = 0; i <= intervals; ++i) {
    const auto y = Problem::to_plain(passes.state_at(i));
    tr.t[i] = t0 + static_cast<double>(i) * dt;
    tr.x[i] = y[0], tr.n[i] = y[1];
    if constexpr (opinion) tr.o[i] = y[2];
  }
  return tr;
}

}  // namespace

LogitState logit_state(const InitialState& s) { return {logit(s.x), logit(s.n), s.o}; }

Trajectory integrate_logit(const ProblemSpec& spec, const LogitState& start, double t0, double dt,
                           long intervals, std::span<const double> u) {
  std::vector<double> zero;
  if (u.empty()) zero.assign(static_cast<std::size_t>(intervals), 0.0), u = zero;
  return with_problem</*logit=*/true>(
      spec, [&](const auto& problem) { return integrate(problem, start, t0, dt, intervals, u); });
}

}  // namespace detail

SimulationResult simulate(const SimulationSpec& spec) {
  const Grid grid = validated_grid(spec);
  SimulationResult r;
  if (spec.control) r.u = spec.control->values;
  r.trajectory =
      detail::integrate_logit(detail::problem_of(spec), detail::logit_state(spec.initial), 0.0,
                              grid.dt, grid.intervals, r.u);
  r.regime = classify(spec.game);
  r.warnings = warnings(spec.game);
  return r;
}

}  // namespace otoc
