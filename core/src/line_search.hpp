// Armijo backtracking along u + s (u* - u), s = beta^l (SPEC §3 step 5).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>

namespace otoc::detail {

struct ArmijoParams {
  double alpha = 0.5;
  double beta = 0.5;
  int max_backtracks = 50;
};

struct ArmijoStep {
  double step;     // beta^l
  int backtracks;  // l
  double J;        // J of the accepted trial
};

// Accepts the smallest l whose trial u + beta^l (u* - u) is finite and gains
// enough:  J(u) - J_trial <= alpha * beta^l * Theta  (Theta <= 0), i.e. a gain
// of at least alpha*beta^l*|Theta|. None within max_backtracks -> nullopt.
//
// Trials are evaluated B at a time: `J_trials(steps, count)` returns the J of
// the first `count` of `steps` (NaN for an infeasible control). The result is
// the same for every B; a larger B only evaluates some trials speculatively.
template <int B, class BatchFn>
std::optional<ArmijoStep> armijo_batched(double J, double theta, const ArmijoParams& p,
                                         BatchFn&& J_trials) {
  for (int l0 = 0; l0 <= p.max_backtracks; l0 += B) {
    const int count = std::min(B, p.max_backtracks + 1 - l0);
    std::array<double, B> steps{};
    for (int b = 0; b < count; ++b) steps[b] = std::pow(p.beta, l0 + b);
    const std::array<double, B> Jt = J_trials(steps, count);
    for (int b = 0; b < count; ++b)
      if (std::isfinite(Jt[b]) && J - Jt[b] <= p.alpha * steps[b] * theta)
        return ArmijoStep{steps[b], l0 + b, Jt[b]};
  }
  return std::nullopt;
}

// One trial at a time: `J_trial(step)` is the objective at u + step (u* - u).
template <class TrialFn>
std::optional<ArmijoStep> armijo(double J, double theta, const ArmijoParams& p, TrialFn&& J_trial) {
  return armijo_batched<1>(J, theta, p, [&](const std::array<double, 1>& steps, int) {
    return std::array<double, 1>{J_trial(steps[0])};
  });
}

}  // namespace otoc::detail
