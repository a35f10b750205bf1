// The forward and backward passes of SPEC §3, generic over the problem type.
//
// Discretisation (the one that reproduces the paper): the control is held
// constant on [t_i, t_{i+1}), t_i = i*dt; the state is integrated by classical
// RK4 at step dt/2, J riding along as an extra state; the costate by RK4
// backward at step dt, reading the states it needs off the stored half-grid.
// A Passes object owns every buffer, so a pass allocates nothing.
#pragma once

#include <array>
#include <cmath>
#include <limits>
#include <span>
#include <vector>

#include "problems.hpp"

namespace otoc::detail {

template <class Problem>
class Passes {
 public:
  using State = typename Problem::State;

  Passes(const Problem& problem, const State& y0, double dt, long intervals)
      : p_(problem), y0_(y0), dt_(dt), N_(intervals),
        half_grid_(2 * intervals + 1), lambda_(intervals + 1) {}

  long intervals() const { return N_; }
  double dt() const { return dt_; }
  const Problem& problem() const { return p_; }

  // States at t = i*dt/2, i = 0..2N, of the last forward pass.
  std::span<State> half_grid() { return half_grid_; }
  std::span<const State> half_grid() const { return half_grid_; }
  std::vector<State>& half_grid_storage() { return half_grid_; }
  const State& state_at(long i) const { return half_grid_[2 * i]; }
  // Costate at t_i, i = 0..N, of the last backward pass.
  const State& costate_at(long i) const { return lambda_[i]; }

  // Integrates the state under the control `u`, writing the half-grid into
  // `out` (2N+1 states). Returns J, or NaN as soon as the state leaves the
  // open box (0,1)^n or stops being finite: such a control is infeasible.
  double forward(std::span<const double> u, std::span<State> out) const {
    return forward_law(out, [&](long i, const State&) { return u[i]; });
  }
  double forward(std::span<const double> u) { return forward(u, half_grid_); }

  // Integrates B trial controls u + steps[b] (u* - u) side by side, each into
  // outs[b], and returns their J (NaN if infeasible). Each lane computes
  // exactly what forward() would; running independent lanes together lets
  // the processor overlap their dependency chains, so B trials cost far less
  // than B passes. Lanes with count <= b are skipped.
  template <int B>
  std::array<double, B> forward_trials(std::span<const double> u, std::span<const double> u_star,
                                       const std::array<double, B>& steps, int count,
                                       std::array<std::vector<State>*, B> outs) const {
    const double h = 0.5 * dt_;
    std::array<State, B> y;
    std::array<double, B> J{};
    std::array<bool, B> alive{};
    for (int b = 0; b < B; ++b) {
      y[b] = y0_;
      alive[b] = b < count;
      if (alive[b]) (*outs[b])[0] = y0_;
    }
    for (long i = 0; i < N_; ++i) {
      for (int s = 1; s <= 2; ++s) {
        for (int b = 0; b < B; ++b) {
          if (!alive[b]) continue;
          const double ub = u[i] + steps[b] * (u_star[i] - u[i]);
          rk4_step(y[b], J[b], ub, h);
          (*outs[b])[2 * i + s] = y[b];
        }
      }
      for (int b = 0; b < B; ++b)
        if (alive[b] && !inside(y[b])) alive[b] = false, J[b] = std::numeric_limits<double>::quiet_NaN();
    }
    for (int b = 0; b < B; ++b)
      if (b >= count || !std::isfinite(J[b])) J[b] = std::numeric_limits<double>::quiet_NaN();
    return J;
  }

  // Closed loop: the control of interval i is law(i, y(t_i)), written to u[i].
  template <class Law>
  double forward_closed_loop(std::span<double> u, Law&& law) {
    return forward_law(half_grid_, [&](long i, const State& y) { return u[i] = law(i, y); });
  }

  // Costate backward along the last forward pass under `u`; lambda(T) = 0.
  void backward(std::span<const double> u) {
    const double h = dt_;
    State lambda = State::Zero();
    lambda_[N_] = lambda;
    for (long i = N_ - 1; i >= 0; --i) {
      const double ui = u[i];
      const State& y_end = half_grid_[2 * i + 2];
      const State& y_mid = half_grid_[2 * i + 1];
      const State& y_start = half_grid_[2 * i];
      const auto A_end = p_.dfdy(y_end, ui);
      const auto A_mid = p_.dfdy(y_mid, ui);
      const auto A_start = p_.dfdy(y_start, ui);
      const State c_end = p_.dLdy(y_end, ui), c_mid = p_.dLdy(y_mid, ui),
                  c_start = p_.dLdy(y_start, ui);
      // lambda' = -(df/dy)^T lambda - dL/dy, integrated from t_{i+1} down to t_i.
      const State k1 = -(A_end.transpose() * lambda) - c_end;
      const State k2 = -(A_mid.transpose() * (lambda - 0.5 * h * k1)) - c_mid;
      const State k3 = -(A_mid.transpose() * (lambda - 0.5 * h * k2)) - c_mid;
      const State k4 = -(A_start.transpose() * (lambda - h * k3)) - c_start;
      lambda -= (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
      lambda_[i] = lambda;
    }
  }

  // u*(t_i) = argmax_v H(y_i, lambda_i, v) into `u_star`; returns
  // Theta(u) = sum_i dt (H(y_i, lambda_i, u_i) - H(y_i, lambda_i, u*_i)) <= 0.
  double direction(std::span<const double> u, std::span<double> u_star) const {
    double theta = 0;
    for (long i = 0; i < N_; ++i) {
      const State& y = half_grid_[2 * i];
      const State& lambda = lambda_[i];
      u_star[i] = p_.argmax_u(y, lambda);
      theta += hamiltonian(p_, y, lambda, u[i]) - hamiltonian(p_, y, lambda, u_star[i]);
    }
    return dt_ * theta;
  }

 private:
  static bool inside(const State& y) { return (y.array() > 0).all() && (y.array() < 1).all(); }

  // One classical RK4 step of the state with J riding along as an extra state.
  void rk4_step(State& y, double& J, double u, double h) const {
    const State k1 = p_.f(y, u);
    const State y2 = y + 0.5 * h * k1;
    const State k2 = p_.f(y2, u);
    const State y3 = y + 0.5 * h * k2;
    const State k3 = p_.f(y3, u);
    const State y4 = y + h * k3;
    const State k4 = p_.f(y4, u);
    J += (h / 6) * (p_.L(y, u) + 2 * p_.L(y2, u) + 2 * p_.L(y3, u) + p_.L(y4, u));
    y += (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
  }

  template <class ControlOf>
  double forward_law(std::span<State> out, ControlOf&& control_of) const {
    const double h = 0.5 * dt_;
    State y = y0_;
    double J = 0;
    out[0] = y;
    for (long i = 0; i < N_; ++i) {
      const double u = control_of(i, y);
      for (int s = 1; s <= 2; ++s) {
        rk4_step(y, J, u, h);
        out[2 * i + s] = y;
      }
      if (!inside(y)) return std::numeric_limits<double>::quiet_NaN();
    }
    return std::isfinite(J) ? J : std::numeric_limits<double>::quiet_NaN();
  }

  Problem p_;
  State y0_;
  double dt_;
  long N_;
  std::vector<State> half_grid_;
  std::vector<State> lambda_;
};

}  // namespace otoc::detail
