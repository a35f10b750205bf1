// Armijo backtracking along u + s (u* - u), s = beta^l (SPEC §3 step 5).
#pragma once

#include <cmath>
#include <optional>

namespace otoc::detail {

struct ArmijoParams {
  double alpha = 0.5;
  double beta = 0.5;
  int max_backtracks = 50;
};

struct ArmijoStep {
  double step;    // beta^l
  int backtracks;  // l
  double J;       // J of the accepted trial
};

// `J_trial(step)` evaluates the objective at u + step (u* - u) (NaN when that
// control is infeasible). Accepts the first finite trial with
//   J(u) - J_trial <= alpha * step * Theta        (Theta <= 0),
// i.e. a gain of at least alpha*step*|Theta|; none within max_backtracks -> nullopt.
template <class TrialFn>
std::optional<ArmijoStep> armijo(double J, double theta, const ArmijoParams& p, TrialFn&& J_trial) {
  for (int l = 0; l <= p.max_backtracks; ++l) {
    const double step = std::pow(p.beta, l);
    const double Jt = J_trial(step);
    if (std::isfinite(Jt) && J - Jt <= p.alpha * step * theta) return ArmijoStep{step, l, Jt};
  }
  return std::nullopt;
}

}  // namespace otoc::detail
