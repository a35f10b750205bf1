// The exact gradient of the discretised objective: reverse mode through the
// RK4 stages of the forward pass (SPEC §3's scheme: the control held on each
// interval, two RK4 steps of dt/2 per interval, J riding along as an extra
// state). Unlike dt * dH/du from the RK4 costate, which approximates the
// gradient of the continuous problem, this is the gradient of exactly the J
// that the forward pass computes (SPEC §7).
#pragma once

#include <algorithm>
#include <cmath>
#include <span>
#include <vector>

#include "passes.hpp"

namespace otoc::detail {

// dJ/du_i for i = 0..N-1 along the last forward pass of `passes` under `u`
// (passes.forward(u) must have run and been feasible). The stage states are
// recomputed from the stored half-grid exactly as the forward pass formed
// them, so nothing but the half-grid is kept.
template <class Problem>
void exact_gradient(const Passes<Problem>& passes, std::span<const double> u,
                    std::span<double> grad) {
  using State = typename Problem::State;
  const Problem& p = passes.problem();
  const long N = passes.intervals();
  const double h = 0.5 * passes.dt();
  const auto& half = passes.half_grid();
  State ybar = State::Zero();  // dJ/dy at the end of the current step; no terminal cost
  for (long i = N - 1; i >= 0; --i) {
    const double ui = u[i];
    double ubar = 0;
    for (int s = 2; s >= 1; --s) {
      const State& y = half[2 * i + s - 1];
      // The forward step's stages, as Passes::rk4_steps forms them.
      const State k1 = p.f(y, ui), a2 = y + 0.5 * h * k1;
      const State k2 = p.f(a2, ui), a3 = y + 0.5 * h * k2;
      const State k3 = p.f(a3, ui), a4 = y + h * k3;
      // y+ = y + h/6 (k1 + 2 k2 + 2 k3 + k4), J += h/6 (L(y) + 2 L(a2) + 2 L(a3) + L(a4)).
      State k1b = (h / 6) * ybar, k2b = (h / 3) * ybar, k3b = (h / 3) * ybar;
      const State k4b = (h / 6) * ybar;
      State next = ybar;
      const State a4b = p.dfdy(a4, ui).transpose() * k4b + (h / 6) * p.dLdy(a4, ui);
      ubar += p.dfdu(a4, ui).dot(k4b) + (h / 6) * p.dLdu(a4, ui);
      next += a4b, k3b += h * a4b;
      const State a3b = p.dfdy(a3, ui).transpose() * k3b + (h / 3) * p.dLdy(a3, ui);
      ubar += p.dfdu(a3, ui).dot(k3b) + (h / 3) * p.dLdu(a3, ui);
      next += a3b, k2b += 0.5 * h * a3b;
      const State a2b = p.dfdy(a2, ui).transpose() * k2b + (h / 3) * p.dLdy(a2, ui);
      ubar += p.dfdu(a2, ui).dot(k2b) + (h / 3) * p.dLdu(a2, ui);
      next += a2b, k1b += 0.5 * h * a2b;
      next += p.dfdy(y, ui).transpose() * k1b + (h / 6) * p.dLdy(y, ui);
      ubar += p.dfdu(y, ui).dot(k1b) + (h / 6) * p.dLdu(y, ui);
      ybar = next;
    }
    grad[i] = ubar;
  }
}

// The max-norm of the projected gradient per unit time: grad_i / dt, except
// that a component pushing u_i out of [lo, hi] where u_i sits on that bound
// counts 0. It is 0 exactly at a KKT point of the discretised problem.
inline double projected_gradient_norm(std::span<const double> u, std::span<const double> grad,
                                      ControlBounds bounds, double dt) {
  double m = 0;
  for (std::size_t i = 0; i < u.size(); ++i) {
    const double g = grad[i];
    if ((u[i] <= bounds.lo && g < 0) || (u[i] >= bounds.hi && g > 0)) continue;
    m = std::max(m, std::abs(g));
  }
  return m / dt;
}

}  // namespace otoc::detail
