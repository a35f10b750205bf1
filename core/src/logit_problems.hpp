// The three control problems in logit coordinates, xi = ln(x/(1-x)) and
// eta = ln(n/(1-n)), with o left plain. The replicator and logistic equations
// read xi' = (g + w u)/epsilon and eta' = -1 + (1+theta) x there, so a
// trajectory near the heteroclinic cycle never rounds onto a corner of the
// box, and the costate lambda_xi = lambda_x x(1-x) stays representable where
// lambda_x overflows. J, H, Theta and u* are the same functions of the state
// in either coordinates; only the discretisation error differs.
#pragma once

#include <complex>

#include "problems.hpp"

namespace otoc::detail {

// x, 1-x, n, 1-n of a logit state, each to full relative precision, from one
// exponential per coordinate (they dominate the cost of a logit pass).
// Templated on the scalar like f and L; the branch is taken on the real part,
// so a complex step follows the same branch as the double it perturbs, and
// exp(z >= 0 ? -z : z) is bit for bit the double's exp(-|z|).
template <class S>
struct LogitPointT {
  S x, cx, n, cn;
  template <class State>
  explicit LogitPointT(const State& z) {
    split(z[0], x, cx);
    split(z[1], n, cn);
  }
  static void split(S z, S& p, S& q) {
    const bool nonnegative = std::real(z) >= 0;
    const S e = std::exp(nonnegative ? -z : z), r = 1.0 / (1.0 + e);
    p = nonnegative ? r : e * r;
    q = nonnegative ? e * r : r;
  }
  S sx() const { return x * cx; }  // dx/dxi
  S sn() const { return n * cn; }  // dn/deta
};
using LogitPoint = LogitPointT<double>;

template <class State>
struct LogitCoordinates {
  static constexpr bool logit = true;
  static State from_plain(const State& y) {
    State z = y;
    z[0] = detail::logit(y[0]), z[1] = detail::logit(y[1]);
    return z;
  }
  static State to_plain(const State& z) {
    State y = z;
    y[0] = open_unit(sigmoid(z[0])), y[1] = open_unit(sigmoid(z[1]));
    return y;
  }
  // Plain component k (0: x, 1: n, 2: o) of a state, and its gradient in
  // these coordinates (dx/dxi = x(1-x), dn/deta = n(1-n)).
  template <class S, int n>
  static S plain(const Vec<S, n>& z, int k) {
    if (k == 2) return z[2];
    S p, q;
    LogitPointT<S>::split(z[k], p, q);
    return p;
  }
  static State plain_gradient(const State& z, int k) {
    State g = State::Zero();
    if (k == 2) {
      if constexpr (State::RowsAtCompileTime > 2) g[2] = 1;  // o exists in the opinion states only
    } else {
      double p, q;
      LogitPoint::split(z[k], p, q);
      g[k] = p * q;
    }
    return g;
  }
  // Only a plain o can leave (0, 1); xi and eta just need to be finite.
  static bool feasible(const State& z) {
    if (!z.allFinite()) return false;
    return State::RowsAtCompileTime == 2 || (z[2] > 0 && z[2] < 1);
  }
};

struct IncentiveLogit : LogitCoordinates<Eigen::Matrix<double, 2, 1>>, IncentiveParameters {
  static constexpr ProblemKind kind = ProblemKind::incentive;
  static constexpr int nx = 2;
  using State = Eigen::Matrix<double, 2, 1>;
  using Jacobian = Eigen::Matrix<double, 2, 2>;

  using IncentiveParameters::IncentiveParameters;

  template <class S>
  OTOC_INLINE Vec<S, 2> f(const Vec<S, 2>& z, S u) const {
    const LogitPointT<S> p(z);
    const S G = terms.g(p.x, p.cx, p.n) + gain.w(p.x, p.cx, p.n, p.cn) * u;
    return {G * inv_eps, -1.0 + (1 + theta) * p.x};
  }
  OTOC_INLINE Jacobian dfdy(const State& z, double u) const {
    const LogitPoint p(z);
    Jacobian J;
    J(0, 0) = (terms.g_x(p.n) + gain.w_x(p.n, p.cn) * u) * inv_eps * p.sx();
    J(0, 1) = (terms.g_m(p.x, p.cx) + gain.w_n(p.x, p.cx) * u) * inv_eps * p.sn();
    J(1, 0) = (1 + theta) * p.sx();
    J(1, 1) = 0;
    return J;
  }
  OTOC_INLINE State dfdu(const State& z, double) const {
    const LogitPoint p(z);
    return {gain.w(p.x, p.cx, p.n, p.cn) * inv_eps, 0};
  }
  template <class S>
  OTOC_INLINE S L(const Vec<S, 2>& z, S u, double w) const {
    const S n = LogitPointT<S>(z).n;
    return w * (objective.reward(C1, n) - C2 * u * u);
  }
  OTOC_INLINE State dLdy(const State& z, double, double w) const {
    const LogitPoint p(z);
    return {0, w * objective.slope_logit(C1, p.n, p.cn)};
  }
  OTOC_INLINE double dLdu(const State&, double u, double w) const {
    return IncentiveParameters::dLdu(u, w);
  }
  // Adds kb^T df/dp + wL dL/dp at (z, u) and discount weight w to bar.
  OTOC_INLINE void add_parameter_adjoint(const State& z, double u, double w, const State& kb,
                                         double wL, ParameterAdjoint& bar) const {
    const LogitPoint p(z);
    bar.inv_eps += kb[0] * (terms.g(p.x, p.cx, p.n) + gain.w(p.x, p.cx, p.n, p.cn) * u);
    bar.add_game(kb[0] * inv_eps, p.x, p.cx, p.n, p.cn);
    bar.theta += kb[1] * p.x;
    bar.add_objective(wL, 1.0, w, objective.reward(1.0, p.n), u);
  }
  // lambda_xi w / epsilon, the same number as lambda_x x(1-x) w / epsilon.
  double switching_function(const State& z, const State& lambda) const {
    return lambda.dot(dfdu(z, 0));
  }
  double argmax_u(const State& z, const State& lambda, double w) const {
    return incentive_argmax(switching_function(z, lambda), C2, w, u_max);
  }
};

// What the two opinion problems share, in (xi, eta, o).
struct OpinionLogitBase : LogitCoordinates<Eigen::Matrix<double, 3, 1>>, OpinionParameters {
  static constexpr int nx = 3;
  using State = Eigen::Matrix<double, 3, 1>;
  using Jacobian = Eigen::Matrix<double, 3, 3>;

  using OpinionParameters::OpinionParameters;

  template <class S>
  OTOC_INLINE void fill_xn(const LogitPointT<S>& p, S o, Vec<S, 3>& out) const {
    out[0] = terms.g(p.x, p.cx, o) * inv_eps;
    out[1] = -1.0 + (1 + theta) * p.x;
  }
  OTOC_INLINE void fill_xn(const LogitPoint& p, double o, Jacobian& J) const {
    J.setZero();
    J(0, 0) = terms.g_x(o) * inv_eps * p.sx();
    J(0, 2) = terms.g_m(p.x, p.cx) * inv_eps;
    J(1, 0) = (1 + theta) * p.sx();
  }
  template <class S>
  OTOC_INLINE S L(const Vec<S, 3>& z, S u, double w) const {
    const S n = LogitPointT<S>(z).n;
    return 0.5 * (w * (objective.reward(C1, n) - C2 * u * u));
  }
  OTOC_INLINE State dLdy(const State& z, double, double w) const {
    const LogitPoint p(z);
    return {0, w * (0.5 * objective.slope_logit(C1, p.n, p.cn)), 0};
  }
  OTOC_INLINE double dLdu(const State&, double u, double w) const {
    return OpinionParameters::dLdu(u, w);
  }
  // Adds kb^T df/dp + wL dL/dp at (z, u) and discount weight w to bar (o'
  // is -gamma (o - n) plus a term without a parameter in both problems).
  OTOC_INLINE void add_parameter_adjoint(const State& z, double u, double w, const State& kb,
                                         double wL, ParameterAdjoint& bar) const {
    const LogitPoint p(z);
    const double o = z[2];
    bar.inv_eps += kb[0] * terms.g(p.x, p.cx, o);
    bar.add_game(kb[0] * inv_eps, p.x, p.cx, o, 1 - o);
    bar.theta += kb[1] * p.x;
    bar.gamma -= kb[2] * (o - p.n);
    bar.add_objective(wL, 0.5, w, objective.reward(1.0, p.n), u);
  }
};

struct PropagandaLogit : OpinionLogitBase {
  static constexpr ProblemKind kind = ProblemKind::propaganda;
  using OpinionLogitBase::OpinionLogitBase;

  template <class S>
  OTOC_INLINE Vec<S, 3> f(const Vec<S, 3>& z, S u) const {
    const LogitPointT<S> p(z);
    const S o = z[2];
    Vec<S, 3> out;
    fill_xn(p, o, out);
    out[2] = -gamma * (o - p.n) + o * (1.0 - o) * u;
    return out;
  }
  OTOC_INLINE Jacobian dfdy(const State& z, double u) const {
    const LogitPoint p(z);
    Jacobian J;
    fill_xn(p, z[2], J);
    J(2, 1) = gamma * p.sn();
    J(2, 2) = -gamma + (1 - 2 * z[2]) * u;
    return J;
  }
  OTOC_INLINE State dfdu(const State& z, double) const { return {0, 0, z[2] * (1 - z[2])}; }
  double argmax_u(const State& z, const State& lambda, double w) const {
    return lambda[2] * z[2] * (1 - z[2]) / (w * C2);
  }
};

struct AwarenessLogit : OpinionLogitBase {
  static constexpr ProblemKind kind = ProblemKind::awareness;
  using OpinionLogitBase::OpinionLogitBase;

  template <class S>
  OTOC_INLINE Vec<S, 3> f(const Vec<S, 3>& z, S u) const {
    const LogitPointT<S> p(z);
    const S o = z[2];
    Vec<S, 3> out;
    fill_xn(p, o, out);
    out[2] = -(gamma + u) * (o - p.n);
    return out;
  }
  OTOC_INLINE Jacobian dfdy(const State& z, double u) const {
    const LogitPoint p(z);
    Jacobian J;
    fill_xn(p, z[2], J);
    J(2, 1) = (gamma + u) * p.sn();
    J(2, 2) = -(gamma + u);
    return J;
  }
  OTOC_INLINE State dfdu(const State& z, double) const { return {0, 0, -(z[2] - sigmoid(z[1]))}; }
  double argmax_u(const State& z, const State& lambda, double w) const {
    return std::max(0.0, -lambda[2] * (z[2] - sigmoid(z[1])) / (w * C2));
  }
};

}  // namespace otoc::detail
