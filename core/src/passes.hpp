// The forward and backward passes of SPEC §3, generic over the problem type.
//
// Discretisation (the one that reproduces the paper): the control is held
// constant on [t_i, t_{i+1}), t_i = i*dt; the state is integrated by classical
// RK4 at step dt/2, J riding along as an extra state; the costate by RK4
// backward at step dt, reading the states it needs off the stored half-grid.
// A Passes object owns every buffer, so a pass allocates nothing.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <span>
#include <vector>

#include "otoc/result.hpp"
#include "problems.hpp"

namespace otoc::detail {

// Thrown out of an interrupted pass (see Interrupt), and out of lbfgsb's line
// search between two of its passes, when SolveHooks::cancel_requested says
// stop. An interrupted pass returns nothing, so its partial J can never be
// taken for a finished one; its caller ends with the last complete iterate.
struct CancelRequested {};

// What an interruptible pass polls every kPollIntervals intervals: true
// throws CancelRequested out of the pass. Empty: the pass runs to its end.
// Polling only tests an integer and calls the hook, so the numbers a pass
// computes are the same bits with or without it.
struct Interrupt {
  const std::function<bool()>* poll = nullptr;
  // 2^14 intervals: tens of milliseconds of a four-lane pass on a loaded
  // core, so a cancel lands within a fraction of a second at the 10^6 grid
  // points validation admits; the paper's grids (at most 10^4 intervals)
  // are never polled inside a pass.
  static constexpr long kPollIntervals = 1L << 14;
  bool armed() const { return poll && *poll; }
  void at(long i) const {
    if ((i & (kPollIntervals - 1)) == 0 && i > 0 && armed() && (*poll)()) throw CancelRequested{};
  }
};

template <class Problem>
class Passes {
 public:
  using State = typename Problem::State;

  Passes(const Problem& problem, const State& y0, double dt, long intervals)
      : p_(problem),
        y0_(y0),
        dt_(dt),
        N_(intervals),
        half_grid_(2 * intervals + 1),
        lambda_(intervals + 1) {
    if (p_.objective.discounted()) {
      weights_.resize(static_cast<std::size_t>(4 * N_ + 1));
      for (long q = 0; q <= 4 * N_; ++q) weights_[q] = p_.objective.discount(quarter_time(q));
    }
  }

  long intervals() const { return N_; }
  double dt() const { return dt_; }
  const Problem& problem() const { return p_; }

  // The RK4 stages of the half-step j (t_j = j dt/2) sit at t_j, t_j + dt/4
  // (twice) and t_j + dt/2: the quarter-grid t = q dt/4, q = 0..4N, on which
  // L's discount weight is tabulated. q dt / 4 is i dt exactly at q = 4i.
  double quarter_time(long q) const { return static_cast<double>(q) * dt_ / 4; }
  // The discount weight w(t) = exp(-rho t) at quarter-grid point q; exactly 1
  // without a discount.
  double weight(long q) const { return weights_.empty() ? 1.0 : weights_[q]; }
  bool discounted() const { return !weights_.empty(); }

  // States at t = i*dt/2, i = 0..2N, of the last forward pass.
  std::vector<State>& half_grid_storage() { return half_grid_; }
  const std::vector<State>& half_grid() const { return half_grid_; }
  const State& state_at(long i) const { return half_grid_[2 * i]; }
  // Closest approach of the last forward pass to the box's boundary.
  double margin() const {
    double m = 1;
    for (const State& y : half_grid_) m = std::min(m, Problem::margin(y));
    return m;
  }
  // The last forward pass's states in plain coordinates at t_i = i*dt for
  // i = 0, s, 2s, ... and N (the last always), s = stride: the result's
  // trajectory at s = 1, a preview of fewer points at a larger s.
  Trajectory states(long stride = 1) const {
    Trajectory tr;
    const auto points = static_cast<std::size_t>(N_ / stride + (N_ % stride ? 2 : 1));
    tr.t.reserve(points), tr.x.reserve(points);
    if constexpr (Problem::nx >= 2) tr.n.reserve(points);
    if constexpr (Problem::nx == 3) tr.o.reserve(points);
    for (long i = 0;; i = std::min(i + stride, N_)) {
      const auto y = Problem::to_plain(state_at(i));
      tr.t.push_back(static_cast<double>(i) * dt_);
      tr.x.push_back(y[0]);
      if constexpr (Problem::nx >= 2) tr.n.push_back(y[1]);
      if constexpr (Problem::nx == 3) tr.o.push_back(y[2]);
      if (i == N_) break;
    }
    return tr;
  }
  // Costate at t_i, i = 0..N, of the last backward pass.
  const State& costate_at(long i) const { return lambda_[i]; }
  std::vector<State>& costate_storage() { return lambda_; }

  // Integrates the state under the control `u`, writing the half-grid into
  // `out` (2N+1 states). Returns J, or NaN as soon as the state becomes
  // infeasible (leaves the open box (0,1)^n, or stops being finite).
  // Interrupted (see Interrupt), `out` is left partial.
  double forward(std::span<const double> u, std::vector<State>& out, Interrupt stop = {}) const {
    return dispatch([&]<bool discounted>() {
      return integrate<1, true, false, discounted>(
          {&out}, [&](long i, int, const State&) { return u[i]; }, stop)[0];
    });
  }
  double forward(std::span<const double> u, Interrupt stop = {}) {
    return forward(u, half_grid_, stop);
  }
  // The same pass, keeping the inner RK4 stage states of every step j
  // (y + h/2 k1, y + h/2 k2, y + h k3 at stages[3j..3j+2], 6N states) for the
  // exact gradient's reverse sweep, which then need not recompute them.
  double forward_keeping_stages(std::span<const double> u, std::vector<State>& stages,
                                Interrupt stop = {}) {
    return dispatch([&]<bool discounted>() {
      return integrate<1, true, true, discounted>(
          {&half_grid_}, [&](long i, int, const State&) { return u[i]; }, stop, stages.data())[0];
    });
  }

  // The same integration without J, for simulation: whether the state stayed
  // feasible. If not, the half-grid ends with the first infeasible whole step.
  bool forward_states(std::span<const double> u) {
    const auto J = integrate<1, /*with_J=*/false>({&half_grid_},
                                                  [&](long i, int, const State&) { return u[i]; });
    return std::isfinite(J[0]);
  }

  // Integrates B trial controls u + steps[b] (u* - u) side by side, each into
  // outs[b], and returns their J (NaN if infeasible). Each lane computes
  // exactly what forward() would; running independent lanes together lets
  // the processor overlap their dependency chains, so B trials cost far less
  // than B passes.
  template <int B>
  std::array<double, B> forward_trials(std::span<const double> u, std::span<const double> u_star,
                                       const std::array<double, B>& steps,
                                       std::array<std::vector<State>*, B> outs,
                                       Interrupt stop = {}) const {
    return dispatch([&]<bool discounted>() {
      return integrate<B, true, false, discounted>(
          outs, [&](long i, int b, const State&) { return u[i] + steps[b] * (u_star[i] - u[i]); },
          stop);
    });
  }

  // Closed loop: the control of interval i is law(i, y(t_i)), written to u[i].
  template <class Law>
  double forward_closed_loop(std::span<double> u, Law&& law) {
    return dispatch([&]<bool discounted>() {
      return integrate<1, true, false, discounted>(
          {&half_grid_}, [&](long i, int, const State& y) { return u[i] = law(i, y); })[0];
    });
  }

  // Costate backward along the last forward pass under `u`; lambda(T) is the
  // gradient of the terminal reward (0 without one).
  // An interruptible pass writes into a buffer of its own and takes it only
  // once complete: interrupted, it leaves the last complete costate in
  // place, so a caller can end with the iterate before.
  void backward(std::span<const double> u, Interrupt stop = {}) {
    if (stop.armed()) lambda_next_.resize(lambda_.size());
    std::vector<State>& out = stop.armed() ? lambda_next_ : lambda_;
    const double h = dt_;
    State lambda = p_.objective.K != 0 ? terminal_gradient(p_, half_grid_[2 * N_]) : State::Zero();
    out[N_] = lambda;
    for (long i = N_ - 1; i >= 0; --i) {
      stop.at(N_ - i);
      const double ui = u[i];
      const State& y_end = half_grid_[2 * i + 2];
      const State& y_mid = half_grid_[2 * i + 1];
      const State& y_start = half_grid_[2 * i];
      const auto A_end = p_.dfdy(y_end, ui);
      const auto A_mid = p_.dfdy(y_mid, ui);
      const auto A_start = p_.dfdy(y_start, ui);
      const State c_end = p_.dLdy(y_end, ui, weight(4 * i + 4)),
                  c_mid = p_.dLdy(y_mid, ui, weight(4 * i + 2)),
                  c_start = p_.dLdy(y_start, ui, weight(4 * i));
      // lambda' = -(df/dy)^T lambda - dL/dy, integrated from t_{i+1} down to t_i.
      const State k1 = -(A_end.transpose() * lambda) - c_end;
      const State k2 = -(A_mid.transpose() * (lambda - 0.5 * h * k1)) - c_mid;
      const State k3 = -(A_mid.transpose() * (lambda - 0.5 * h * k2)) - c_mid;
      const State k4 = -(A_start.transpose() * (lambda - h * k3)) - c_start;
      lambda -= (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
      out[i] = lambda;
    }
    if (stop.armed()) std::swap(lambda_, lambda_next_);
  }

  // u*(t_i) = argmax_v H(y_i, lambda_i, v) into `u_star`; returns
  // Theta(u) = sum_i dt (H(y_i, lambda_i, u_i) - H(y_i, lambda_i, u*_i)) <= 0.
  double direction(std::span<const double> u, std::span<double> u_star) const {
    double theta = 0;
    for (long i = 0; i < N_; ++i) {
      const State& y = half_grid_[2 * i];
      const State& lambda = lambda_[i];
      const double w = weight(4 * i);
      u_star[i] = p_.argmax_u(y, lambda, w);
      theta += hamiltonian(p_, y, lambda, u[i], w) - hamiltonian(p_, y, lambda, u_star[i], w);
    }
    return dt_ * theta;
  }

 private:
  // Calls fn.template operator()<discounted>() with the pass's discount
  // known at compile time: without one every weight is the constant 1, which
  // the compiler folds away, so the paper's pass runs its own instructions.
  template <class Fn>
  decltype(auto) dispatch(Fn&& fn) const {
    return discounted() ? fn.template operator()<true>() : fn.template operator()<false>();
  }

  // B lanes of the forward integration; lane b's control on interval i is
  // control_of(i, b, y_b(t_i)). A lane that leaves the box gets J = NaN; the
  // pass ends early once every lane has. With_J = false leaves J at 0.
  template <int B, bool with_J = true, bool keep_stages = false, bool discounted = false,
            class ControlOf>
  std::array<double, B> integrate(std::array<std::vector<State>*, B> outs, ControlOf&& control_of,
                                  Interrupt stop = {}, State* stages = nullptr) const {
    const double h = 0.5 * dt_;
    std::array<State, B> y;
    std::array<double, B> J{}, u{};
    std::array<bool, B> alive;
    for (int b = 0; b < B; ++b) y[b] = y0_, alive[b] = true, (*outs[b])[0] = y0_;
    for (long i = 0; i < N_; ++i) {
      stop.at(i);
      for (int b = 0; b < B; ++b) u[b] = control_of(i, b, y[b]);
      for (int s = 1; s <= 2; ++s) {
        const long q = 4 * i + 2 * (s - 1);  // the step's start on the quarter-grid
        const double w0 = discounted ? weights_[q] : 1.0, wm = discounted ? weights_[q + 1] : 1.0,
                     w1 = discounted ? weights_[q + 2] : 1.0;
        rk4_steps<B, with_J, keep_stages>(y, J, u, h, w0, wm, w1,
                                          keep_stages ? stages + 3 * (2 * i + s - 1) : nullptr);
        for (int b = 0; b < B; ++b) (*outs[b])[2 * i + s] = y[b];
      }
      bool any_alive = false;
      for (int b = 0; b < B; ++b) any_alive |= (alive[b] = alive[b] && p_.feasible(y[b]));
      if (!any_alive) break;
    }
    if (with_J && p_.objective.K != 0)
      for (int b = 0; b < B; ++b)
        if (alive[b]) J[b] += terminal_reward(p_, y[b]);
    for (int b = 0; b < B; ++b)
      if (!alive[b] || !std::isfinite(J[b])) J[b] = std::numeric_limits<double>::quiet_NaN();
    return J;
  }

  // One classical RK4 step in each lane, J riding along as an extra state,
  // L weighted at each stage's own time (w0 at the start, wm at the
  // midpoint, w1 at the end). Written stage by stage across the lanes so
  // their chains interleave.
  template <int B, bool with_J, bool keep_stages>
  [[gnu::always_inline]] void rk4_steps(std::array<State, B>& y, std::array<double, B>& J,
                                        const std::array<double, B>& u, double h, double w0,
                                        double wm, double w1, State* stages) const {
    std::array<State, B> k1, k2, k3, k4, y2, y3, y4;
    for (int b = 0; b < B; ++b) k1[b] = p_.f(y[b], u[b]), y2[b] = y[b] + 0.5 * h * k1[b];
    for (int b = 0; b < B; ++b) k2[b] = p_.f(y2[b], u[b]), y3[b] = y[b] + 0.5 * h * k2[b];
    for (int b = 0; b < B; ++b) k3[b] = p_.f(y3[b], u[b]), y4[b] = y[b] + h * k3[b];
    if constexpr (keep_stages) stages[0] = y2[0], stages[1] = y3[0], stages[2] = y4[0];
    for (int b = 0; b < B; ++b) {
      k4[b] = p_.f(y4[b], u[b]);
      if constexpr (with_J)
        J[b] += (h / 6) * (p_.L(y[b], u[b], w0) + 2 * p_.L(y2[b], u[b], wm) +
                           2 * p_.L(y3[b], u[b], wm) + p_.L(y4[b], u[b], w1));
      y[b] += (h / 6) * (k1[b] + 2 * k2[b] + 2 * k3[b] + k4[b]);
    }
  }

  Problem p_;
  State y0_;
  double dt_;
  long N_;
  std::vector<State> half_grid_;
  std::vector<State> lambda_;
  std::vector<State> lambda_next_;  // an interruptible backward pass's, until it completes
  std::vector<double> weights_;     // w(q dt/4), q = 0..4N; empty without a discount
};

}  // namespace otoc::detail
