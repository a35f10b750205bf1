// One solve in a few numbers: the row a parameter sweep keeps per point, and
// the columns the CLI's JSON lines, the service's table and its CSV share.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "otoc/result.hpp"
#include "otoc/spec.hpp"

namespace otoc {

struct SolveSummary {
  double J = 0, theta = 0;
  double gradient_norm = 0;  // SolveResult::gradient_norm
  SolveStatus solver_status = SolveStatus::iterations;
  Convergence convergence = Convergence::undetermined;  // SolveResult::convergence
  int iterations_done = 0;
  double solve_ms = 0;
  double x_T = 0, n_T = 0;
  std::optional<double> o_T;  // opinion model only
  double mean_abs_u = 0, max_abs_u = 0;
  // Incentive problem: sign changes of u along the grid (a bang-bang
  // control's switches); the opinion problems have none.
  std::optional<int> switches;
  // The resource's lowest point on the returned trajectory (t_i = i dt); with
  // a floor, the time (sum of dt over those t_i) n spends below it, more than
  // 1e-6 under, and the floor's max_violation and price (null without one, or
  // for "max"; price null where the floor is not held).
  double n_lowest = 0;
  // The mean resource (1/T_f) * integral of n over [0, T_f], by the
  // trapezoid rule on t_i = i dt: the other axis of a floor's trade-off.
  double n_mean = 0;
  std::optional<double> time_below_floor, max_violation, price;
  std::string regime;  // classify(spec.game).label
  // SolveResult::warnings: the game's, the solver's (J's rounding near the
  // corners, a restart in logit coordinates), a multi-start's.
  std::vector<std::string> warnings;
  // SolveResult::sensitivities (solver.sensitivities): a sweep row's dJ columns.
  std::vector<Sensitivity> sensitivities;
};

// Needs r.has_solution().
SolveSummary summarise(const ProblemSpec&, const SolveResult&);

}  // namespace otoc
