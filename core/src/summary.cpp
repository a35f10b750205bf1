#include "otoc/summary.hpp"

#include <algorithm>
#include <cmath>

#include "otoc/regime.hpp"

namespace otoc {

SolveSummary summarise(const ProblemSpec& spec, const SolveResult& r) {
  SolveSummary s;
  s.J = r.J;
  s.theta = r.theta;
  s.gradient_norm = r.gradient_norm;
  s.solver_status = r.status;
  s.convergence = r.convergence;
  s.iterations_done = r.iterations_done();
  s.solve_ms = r.stats.solve_ms;
  s.x_T = r.trajectory.x.back();
  s.n_T = r.trajectory.n.back();
  if (!r.trajectory.o.empty()) s.o_T = r.trajectory.o.back();
  double sum = 0;
  for (double u : r.u) sum += std::abs(u), s.max_abs_u = std::max(s.max_abs_u, std::abs(u));
  s.mean_abs_u = r.u.empty() ? 0 : sum / static_cast<double>(r.u.size());
  if (spec.problem == ProblemKind::incentive) {
    int switches = 0, sign = 0;
    for (double u : r.u) {
      const int s_u = (u > 0) - (u < 0);
      if (s_u != 0 && sign != 0 && s_u != sign) ++switches;
      if (s_u != 0) sign = s_u;
    }
    s.switches = switches;
  }
  const std::vector<double>& n = r.trajectory.n;
  s.n_lowest = *std::min_element(n.begin(), n.end());
  if (n.size() > 1) {
    double area = 0;
    for (std::size_t i = 1; i < n.size(); ++i) area += n[i - 1] + n[i];
    s.n_mean = area / (2.0 * static_cast<double>(n.size() - 1));
  } else {
    s.n_mean = n.front();
  }
  if (spec.constraints && !spec.constraints->n_min_max && r.constraints) {
    const double floor = spec.constraints->n_min, dt = spec.solver.dt;
    long below = 0;
    for (double n_i : n) below += n_i < floor - 1e-6 ? 1 : 0;
    s.time_below_floor = static_cast<double>(below) * dt;
    s.max_violation = r.constraints->max_violation;
    s.price = r.constraints->price;
  }
  s.regime = classify(spec.game).label;
  s.warnings = r.warnings;
  s.sensitivities = r.sensitivities;
  return s;
}

}  // namespace otoc
