// The exact gradient of the discretised objective: reverse mode through the
// RK4 stages of the forward pass (SPEC §3's scheme: the control held on each
// interval, two RK4 steps of dt/2 per interval, J riding along as an extra
// state). Unlike dt * dH/du from the RK4 costate, which approximates the
// gradient of the continuous problem, this is the gradient of exactly the J
// that the forward pass computes (SPEC §7).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <span>
#include <vector>

#include "passes.hpp"
#include "problem_types.hpp"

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

// The partials a reverse step applies at one point (y, u): df/dy, df/du,
// dL/dy, dL/du. A problem may provide them as point(y, u) with apply(), on
// its Jacobian's non-zeros and sharing f's subexpressions; otherwise they are
// formed from dfdy and friends.
// (L's partials at the discount weight w of the point's time.)
template <class Problem>
struct GenericPoint {
  typename Problem::Jacobian A;
  typename Problem::State fu, ly;
  double lu;
};
template <class Problem>
OTOC_INLINE inline auto point_at(const Problem& p, const typename Problem::State& y, double u,
                                 double w) {
  if constexpr (requires { p.point(y, u, w); }) {
    return p.point(y, u, w);
  } else {
    return GenericPoint<Problem>{p.dfdy(y, u), p.dfdu(y, u), p.dLdy(y, u, w), p.dLdu(y, u, w)};
  }
}
// The partials at two points under one control: a problem may form them
// together, points(a, b, u, wa, wb) (two lanes of one instruction stream).
template <class Problem>
OTOC_INLINE inline auto points_at(const Problem& p, const typename Problem::State& a,
                                  const typename Problem::State& b, double u, double wa,
                                  double wb) {
  if constexpr (requires { p.points(a, b, u, wa, wb); }) {
    return p.points(a, b, u, wa, wb);
  } else {
    using Point = decltype(point_at(p, a, u, wa));
    return std::array<Point, 2>{point_at(p, a, u, wa), point_at(p, b, u, wb)};
  }
}
// The partials at (y, u) given those at (y, u') (the same point under
// another control, at the same time w): a problem may form only the ones
// that depend on u.
template <class Problem, class Point>
OTOC_INLINE inline Point point_under(const Problem& p, const Point& d,
                                     const typename Problem::State& y, double u, double w) {
  if constexpr (requires { p.with_control(d, y, u); }) {
    return p.with_control(d, y, u);
  } else {
    return point_at(p, y, u, w);
  }
}
// kb^T df/dy + w dL/dy at a point, adding kb^T df/du + w dL/du to ubar.
template <class Problem, class Point>
OTOC_INLINE inline typename Problem::State apply_at(const Problem& p, const Point& d,
                                                    const typename Problem::State& kb, double w,
                                                    double& ubar) {
  if constexpr (requires { p.apply(d, kb, w, ubar); }) {
    return p.apply(d, kb, w, ubar);
  } else {
    ubar += dot(d.fu, kb) + w * d.lu;
    return transposed_times(d.A, kb, w, d.ly);
  }
}

// What a caller adds to J for the reverse sweep to differentiate: a function
// of the half-grid states (a floor's penalty), given by its gradient at each
// state y_j, j = 0..2N, in the problem's coordinates; and the weight of J
// itself in the sum (0: the sweep differentiates the added function alone).
template <class State>
struct StateTerms {
  const std::vector<State>* gradient = nullptr;  // 2N+1 states; none: nothing added
  double objective_weight = 1;
};

// dJ/du_i for i = 0..N-1 along the last forward pass of `passes` under `u`
// (passes.forward(u) must have run and been feasible), J with its terminal
// reward and its running term at each stage's discount weight; with `terms`,
// the derivative of objective_weight J plus the function whose state
// gradients terms.gradient holds. The stage states are
// recomputed from the stored half-grid exactly as the forward pass formed
// them, unless `stages` holds them (Passes::forward_keeping_stages along the
// same pass: the sweep then evaluates no f, only the partials at four points
// per step). With `costate`, the same sweep also integrates the RK4 costate
// into it (N+1 states; Passes::backward's scheme, equal to it to rounding).
// That scheme reads the partials at t_{i+1}, the midpoint and t_i, which the
// gradient's steps formed already at their first stages (at t_{i+1} under
// the next interval's control, of which only the u-dependent ones are
// redone), so an L-BFGS-B iterate's costate costs four applications per
// interval and no pass of its own.
//
// With `parameters`, the same sweep also accumulates dJ/dp for the model's
// parameters (ParameterAdjoint: each stage's adjoint kb times df/dp, plus
// L's weight times dL/dp) and leaves dJ/dy(0) in `initial`: the
// sensitivities, exact for the discretised J as the gradient is.
template <class Problem, bool discounted, bool with_parameters = false>
OTOC_INLINE inline void exact_gradient_sweep(const Passes<Problem>& passes,
                                             std::span<const double> u, std::span<double> grad,
                                             std::vector<typename Problem::State>* costate,
                                             const std::vector<typename Problem::State>* stages,
                                             StateTerms<typename Problem::State> terms,
                                             ParameterAdjoint* parameters = nullptr,
                                             typename Problem::State* initial = nullptr) {
  using State = typename Problem::State;
  constexpr int n = Problem::nx;
  const Problem p = passes.problem();  // a copy: stores through grad and costate cannot alias it
  const long N = passes.intervals();
  const double h = 0.5 * passes.dt(), H = passes.dt();
  // The RK4 weights of L's stages in J, times J's weight in the sum (the
  // same bits as h/6 and h/3 at weight 1).
  const double w6 = (h / 6) * terms.objective_weight, w3 = (h / 3) * terms.objective_weight;
  const auto& half = passes.half_grid();
  const std::vector<State>* added = terms.gradient;
  auto weight = [&](long q) { return discounted ? passes.weight(q) : 1.0; };
  using Point = decltype(point_at(p, half[0], 0.0, 1.0));
  // dJ/dy at the end of the current step: at T_f the terminal reward's.
  State ybar = p.objective.K != 0
                   ? State(terms.objective_weight * terminal_gradient(p, half[2 * N]))
                   : State::Zero();
  if (added) ybar += (*added)[2 * N];
  State lambda = p.objective.K != 0 ? terminal_gradient(p, half[2 * N]) : State::Zero();
  if (costate) (*costate)[N] = lambda;
  Point next_start{};  // the partials at t_{i+1} under u_{i+1}, from the interval after
  for (long i = N - 1; i >= 0; --i) {
    const double ui = u[i];
    double ubar = 0;
    Point first[2];  // the partials at t_i + h (s = 2) and t_i (s = 1) under u_i
    for (int s = 2; s >= 1; --s) {
      const long step = 2 * i + s - 1;
      const long q = 2 * step;  // the step's start on the quarter-grid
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
      const double wm = weight(q + 1);
      const auto [d4, d3] = points_at(p, a4, a3, ui, weight(q + 2), wm);
      const auto [d2, d1] = points_at(p, a2, y, ui, wm, weight(q));
      State kb, next;
      // The parameters' share of a stage, at its state, weight and adjoint.
      auto add_parameters = [&](const State& at, long quarter, double wL) {
        if constexpr (with_parameters)
          p.add_parameter_adjoint(at, ui, weight(quarter), kb, wL, *parameters);
      };
      for (int j = 0; j < n; ++j) kb[j] = (h / 6) * ybar[j];
      const State a4b = apply_at(p, d4, kb, w6, ubar);
      add_parameters(a4, q + 2, w6);
      for (int j = 0; j < n; ++j) kb[j] = (h / 3) * ybar[j] + h * a4b[j];
      const State a3b = apply_at(p, d3, kb, w3, ubar);
      add_parameters(a3, q + 1, w3);
      for (int j = 0; j < n; ++j) kb[j] = (h / 3) * ybar[j] + 0.5 * h * a3b[j];
      const State a2b = apply_at(p, d2, kb, w3, ubar);
      add_parameters(a2, q + 1, w3);
      for (int j = 0; j < n; ++j) kb[j] = (h / 6) * ybar[j] + 0.5 * h * a2b[j];
      if (costate) first[2 - s] = d1;
      const State a1b = apply_at(p, d1, kb, w6, ubar);
      add_parameters(y, q, w6);
      for (int j = 0; j < n; ++j) next[j] = ybar[j] + a4b[j] + a3b[j] + a2b[j] + a1b[j];
      ybar = next;
      if (added) ybar += (*added)[step];
    }
    grad[i] = ubar;
    if (costate) {
      // Passes::backward's step from t_{i+1} down to t_i,
      // lambda' = -(df/dy)^T lambda - dL/dy, on the states at t_{i+1}, the midpoint, t_i.
      double unused = 0;
      const Point end = i + 1 < N
                            ? point_under(p, next_start, half[2 * i + 2], ui, weight(4 * i + 4))
                            : point_at(p, half[2 * i + 2], ui, weight(4 * i + 4));
      const State k1 = -apply_at(p, end, lambda, 1.0, unused);
      State t;
      for (int j = 0; j < n; ++j) t[j] = lambda[j] - 0.5 * H * k1[j];
      const State k2 = -apply_at(p, first[0], t, 1.0, unused);
      for (int j = 0; j < n; ++j) t[j] = lambda[j] - 0.5 * H * k2[j];
      const State k3 = -apply_at(p, first[0], t, 1.0, unused);
      for (int j = 0; j < n; ++j) t[j] = lambda[j] - H * k3[j];
      const State k4 = -apply_at(p, first[1], t, 1.0, unused);
      for (int j = 0; j < n; ++j) lambda[j] -= (H / 6) * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
      (*costate)[i] = lambda;
      next_start = first[1];
    }
  }
  if (initial) *initial = ybar;
}

template <class Problem>
[[gnu::noinline]] void exact_gradient(const Passes<Problem>& passes, std::span<const double> u,
                                      std::span<double> grad,
                                      std::vector<typename Problem::State>* costate = nullptr,
                                      const std::vector<typename Problem::State>* stages = nullptr,
                                      StateTerms<typename Problem::State> terms = {}) {
  if (passes.discounted())
    exact_gradient_sweep<Problem, true>(passes, u, grad, costate, stages, terms);
  else
    exact_gradient_sweep<Problem, false>(passes, u, grad, costate, stages, terms);
}

// The sensitivities' sweep: dJ/du into grad as exact_gradient() gives it
// (without stages or costate), dJ/dp returned, dJ/dy(0) (in the problem's
// coordinates) into `initial`.
template <class Problem>
[[gnu::noinline]] ParameterAdjoint parameter_gradient(
    const Passes<Problem>& passes, std::span<const double> u, std::span<double> grad,
    typename Problem::State& initial, StateTerms<typename Problem::State> terms = {}) {
  ParameterAdjoint bar;
  if (passes.discounted())
    exact_gradient_sweep<Problem, true, true>(passes, u, grad, nullptr, nullptr, terms, &bar,
                                              &initial);
  else
    exact_gradient_sweep<Problem, false, true>(passes, u, grad, nullptr, nullptr, terms, &bar,
                                               &initial);
  return bar;
}

// Every problem type's sweep is compiled once, in exact_gradient.cpp, with
// the options core/CMakeLists.txt gives that file (the sweep is twice as fast
// at -O3, the same bits); every other file links to those instantiations.
// The list is ProblemTypes (exact_gradient.cpp checks that it is).
#define OTOC_SWEEP_OF(P)                                                               \
  void exact_gradient<P>(const Passes<P>&, std::span<const double>, std::span<double>, \
                         std::vector<P::State>*, const std::vector<P::State>*,         \
                         StateTerms<P::State>);
#define OTOC_PARAMETER_SWEEP_OF(P)                                                  \
  ParameterAdjoint parameter_gradient<P>(const Passes<P>&, std::span<const double>, \
                                         std::span<double>, P::State&, StateTerms<P::State>);
#define OTOC_EVERY_PROBLEM_TYPE(X) \
  X(IncentiveProblem)              \
  X(PropagandaProblem) X(AwarenessProblem) X(IncentiveLogit) X(PropagandaLogit) X(AwarenessLogit)
#define OTOC_EXTERN_SWEEP(P) \
  extern template OTOC_SWEEP_OF(P) extern template OTOC_PARAMETER_SWEEP_OF(P)
OTOC_EVERY_PROBLEM_TYPE(OTOC_EXTERN_SWEEP)
#undef OTOC_EXTERN_SWEEP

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
