// SPEC §3's forward pass for one control on any scalar S: the control held on
// each interval, two RK4 steps of dt/2, J riding along as an extra state.
// Passes::integrate is the solver's pass (several lanes at once, the half-grid
// kept); this one serves the scalars it does not take: std::complex<double>
// for the tests' complex-step derivatives, and long double for the check of
// J's rounding near the corners of the state box (solve.cpp). At S = double
// it computes Passes::forward's J bit for bit (test_complex_step checks).
#pragma once

#include <cstddef>

#include "problems.hpp"

namespace otoc::detail {

template <class S, class Problem, class Controls>
S forward_J(const Problem& p, Vec<S, Problem::nx> y, const Controls& u, double dt) {
  using V = Vec<S, Problem::nx>;
  const double h = 0.5 * dt;
  // The discount weight at quarter-grid point q, as Passes tabulates it.
  auto w = [&](long q) {
    return p.objective.discounted() ? p.objective.discount(static_cast<double>(q) * dt / 4) : 1.0;
  };
  S J = 0.0;
  for (std::size_t i = 0; i < u.size(); ++i) {
    const S ui = static_cast<S>(u[i]);
    for (int s = 1; s <= 2; ++s) {
      const long q = 4 * static_cast<long>(i) + 2 * (s - 1);
      const V k1 = p.f(y, ui), y2 = y + 0.5 * h * k1;
      const V k2 = p.f(y2, ui), y3 = y + 0.5 * h * k2;
      const V k3 = p.f(y3, ui), y4 = y + h * k3;
      const V k4 = p.f(y4, ui);
      J += (h / 6) * (p.L(y, ui, w(q)) + 2.0 * p.L(y2, ui, w(q + 1)) + 2.0 * p.L(y3, ui, w(q + 1)) +
                      p.L(y4, ui, w(q + 2)));
      y += (h / 6) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
  }
  if (p.objective.K != 0) J += terminal_reward(p, y);
  return J;
}

}  // namespace otoc::detail
