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

// What a reverse step needs of f and L at one point: df/dy, df/du, dL/dy, dL/du.
// A^T v + w c for the small fixed sizes of a state, written out: Eigen's
// expression for it stayed an out-of-line call per stage at -O2.
template <class Jacobian, class State>
OTOC_INLINE inline State transposed_times(const Jacobian& A, const State& v, double w,
                                          const State& c) {
  State r;
  for (int j = 0; j < State::RowsAtCompileTime; ++j) {
    double sum = w * c[j];
    for (int i = 0; i < State::RowsAtCompileTime; ++i) sum += A(i, j) * v[i];
    r[j] = sum;
  }
  return r;
}
template <class State>
OTOC_INLINE inline double dot(const State& a, const State& b) {
  double sum = 0;
  for (int j = 0; j < State::RowsAtCompileTime; ++j) sum += a[j] * b[j];
  return sum;
}

// One point a of a reverse step, weighted kb in f and w in L: adds
// kb^T df/du + w dL/du to ubar and returns kb^T df/dy + w dL/dy. A problem
// may provide it as vjp(), written on its Jacobian's non-zeros; otherwise
// it is formed from dfdy and friends.
template <class Problem>
OTOC_INLINE inline typename Problem::State point_adjoint(const Problem& p,
                                                         const typename Problem::State& a, double u,
                                                         const typename Problem::State& kb,
                                                         double w, double& ubar) {
  if constexpr (requires { p.vjp(a, u, kb, w, ubar); }) {
    return p.vjp(a, u, kb, w, ubar);
  } else {
    ubar += dot(p.dfdu(a, u), kb) + w * p.dLdu(a, u);
    return transposed_times(p.dfdy(a, u), kb, w, p.dLdy(a, u));
  }
}

// dJ/du_i for i = 0..N-1 along the last forward pass of `passes` under `u`
// (passes.forward(u) must have run and been feasible). The stage states are
// recomputed from the stored half-grid exactly as the forward pass formed
// them, unless `stages` holds them (Passes::forward_keeping_stages along the
// same pass: the sweep then costs four point adjoints per step and no model
// evaluation). With `costate`, the same sweep
// also integrates the RK4 costate into it (N+1 states; Passes::backward's
// scheme, equal to it to rounding), so an L-BFGS-B iterate's costate costs
// four more point adjoints per interval instead of a pass of its own.
template <class Problem>
void exact_gradient(const Passes<Problem>& passes, std::span<const double> u,
                    std::span<double> grad, std::vector<typename Problem::State>* costate = nullptr,
                    const std::vector<typename Problem::State>* stages = nullptr) {
  using State = typename Problem::State;
  constexpr int n = Problem::nx;
  const Problem p = passes.problem();  // a copy: stores through grad and costate cannot alias it
  const long N = passes.intervals();
  const double h = 0.5 * passes.dt(), H = passes.dt();
  const auto& half = passes.half_grid();
  State ybar = State::Zero();  // dJ/dy at the end of the current step; no terminal cost
  State lambda = State::Zero();
  if (costate) (*costate)[N] = lambda;
  for (long i = N - 1; i >= 0; --i) {
    const double ui = u[i];
    double ubar = 0;
    for (int s = 2; s >= 1; --s) {
      const long step = 2 * i + s - 1;
      const State& y = half[step];
      State a2, a3, a4;
      if (stages) {
        a2 = (*stages)[3 * step], a3 = (*stages)[3 * step + 1], a4 = (*stages)[3 * step + 2];
      } else {  // the forward step's stages, as Passes::rk4_steps forms them
        a2 = y + 0.5 * h * p.f(y, ui);
        a3 = y + 0.5 * h * p.f(a2, ui);
        a4 = y + h * p.f(a3, ui);
      }
      // y+ = y + h/6 (k1 + 2 k2 + 2 k3 + k4), J += h/6 (L(y) + 2 L(a2) + 2 L(a3) + L(a4)):
      // the adjoints of the stages, last first.
      State kb, next;
      for (int j = 0; j < n; ++j) kb[j] = (h / 6) * ybar[j];
      const State a4b = point_adjoint(p, a4, ui, kb, h / 6, ubar);
      for (int j = 0; j < n; ++j) kb[j] = (h / 3) * ybar[j] + h * a4b[j];
      const State a3b = point_adjoint(p, a3, ui, kb, h / 3, ubar);
      for (int j = 0; j < n; ++j) kb[j] = (h / 3) * ybar[j] + 0.5 * h * a3b[j];
      const State a2b = point_adjoint(p, a2, ui, kb, h / 3, ubar);
      for (int j = 0; j < n; ++j) kb[j] = (h / 6) * ybar[j] + 0.5 * h * a2b[j];
      const State a1b = point_adjoint(p, y, ui, kb, h / 6, ubar);
      for (int j = 0; j < n; ++j) next[j] = ybar[j] + a4b[j] + a3b[j] + a2b[j] + a1b[j];
      ybar = next;
    }
    grad[i] = ubar;
    if (costate) {
      // Passes::backward's step from t_{i+1} down to t_i,
      // lambda' = -(df/dy)^T lambda - dL/dy, on the states at t_{i+1}, the midpoint, t_i.
      double unused = 0;
      const State &y_end = half[2 * i + 2], &y_mid = half[2 * i + 1], &y_start = half[2 * i];
      const State k1 = -point_adjoint(p, y_end, ui, lambda, 1.0, unused);
      State t;
      for (int j = 0; j < n; ++j) t[j] = lambda[j] - 0.5 * H * k1[j];
      const State k2 = -point_adjoint(p, y_mid, ui, t, 1.0, unused);
      for (int j = 0; j < n; ++j) t[j] = lambda[j] - 0.5 * H * k2[j];
      const State k3 = -point_adjoint(p, y_mid, ui, t, 1.0, unused);
      for (int j = 0; j < n; ++j) t[j] = lambda[j] - H * k3[j];
      const State k4 = -point_adjoint(p, y_start, ui, t, 1.0, unused);
      for (int j = 0; j < n; ++j) lambda[j] -= (H / 6) * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
      (*costate)[i] = lambda;
    }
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
