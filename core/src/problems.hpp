// The three control problems of SPEC §2 as small value types. Each provides
// f(y,u), df/dy, df/du, L(y,u), dL/dy, dL/du and argmax_u H(y, lambda, u), with
// fixed-size Eigen types, and says which ProblemKind it solves; the integrators
// and the solver are generic over them. problem_types.hpp lists every type.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "model.hpp"
#include "otoc/spec.hpp"

namespace otoc::detail {

// f and L are templates on the scalar S so that the tests can differentiate
// the forward pass by complex step (S = std::complex<double>); the solver
// runs the S = double instantiation, which is the plain double code.
template <class S, int n>
using Vec = Eigen::Matrix<S, n, 1>;

// The coordinates a problem integrates in. Plain problems integrate y itself;
// the logit ones (logit_problems.hpp) integrate (logit x, logit n[, o]).
template <class State>
struct PlainCoordinates {
  static constexpr bool logit = false;
  static State from_plain(const State& y) { return y; }
  static State to_plain(const State& z) { return z; }
  // Plain component k (0: x, 1: n) of a state, and its gradient in these
  // coordinates: what a function of x or n alone (the terminal reward, a
  // floor's penalty) needs.
  template <class S, int n>
  static S plain(const Vec<S, n>& y, int k) {
    return y[k];
  }
  static State plain_gradient(const State&, int k) {
    State g = State::Zero();
    g[k] = 1;
    return g;
  }
  // A state outside the open box (0,1)^n, or not finite, is infeasible.
  static bool feasible(const State& y) { return (y.array() > 0).all() && (y.array() < 1).all(); }
  // Distance to the box's boundary, below which 1 - y has lost its digits.
  static double margin(const State& y) { return std::min(y.minCoeff(), 1 - y.maxCoeff()); }
};

// The admissible controls of each problem (SPEC §2), u in [lo, hi]; u_max
// bounds the incentive only (a simulation's fixed control passes infinity).
struct ControlBounds {
  double lo, hi;
};
inline ControlBounds control_bounds(ProblemKind kind, double u_max) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  switch (kind) {
    case ProblemKind::incentive: return {-u_max, u_max};
    case ProblemKind::propaganda: return {-inf, inf};
    case ProblemKind::awareness: break;
  }
  return {0, inf};
}

// argmax over |u| <= u_max of phi u - w C2 u^2, the incentive Hamiltonian's u
// part at discount weight w: bang-bang for C2 = 0 (+u_max where phi = 0),
// else clamped.
inline double incentive_argmax(double phi, double C2, double w, double u_max) {
  if (C2 == 0) return phi >= 0 ? u_max : -u_max;
  return std::clamp(phi / (2 * (w * C2)), -u_max, u_max);
}

// The objective's terms beyond the paper's (SPEC §8), shared by every problem
// type: the running reward r(n) (n^p or log n), the discount weight w(t) =
// exp(-rho t) by which L is multiplied at each RK4 stage's own time, and the
// terminal reward K n(T_f). At the defaults (p = 2, rho = 0, K = 0) each
// expression below is the paper's, evaluated in the same order, so every
// preset keeps its bits: n * n for n^2, (2 C) n for its slope, and a weight
// of exactly 1 (x * 1 is x).
struct ObjectiveTerms {
  enum class Form { square, power, log };
  Form form;
  double p;    // Form::power
  double rho;  // discount rate
  double K;    // terminal weight

  explicit ObjectiveTerms(const ProblemSpec& s)
      : form(s.reward.kind == RewardKind::log ? Form::log
             : s.reward.p == 2                ? Form::square
                                              : Form::power),
        p(s.reward.p),
        rho(s.discount),
        K(s.terminal) {}

  // C r(n), on any scalar (complex for the tests' complex step).
  template <class S>
  OTOC_INLINE S reward(double C, S n) const {
    switch (form) {
      case Form::square: break;
      case Form::power: return C * std::pow(n, p);
      case Form::log: return C * std::log(n);
    }
    return C * n * n;
  }
  // C r'(n).
  OTOC_INLINE double slope(double C, double n) const {
    switch (form) {
      case Form::square: break;
      case Form::power: return C * (p * std::pow(n, p - 1));
      case Form::log: return C / n;
    }
    return 2 * C * n;
  }
  // C dr/deta = C r'(n) n (1 - n) in logit coordinates, from n and cn = 1 - n,
  // without forming r'(n), which overflows as n goes to 0 for p < 1 and log.
  OTOC_INLINE double slope_logit(double C, double n, double cn) const {
    switch (form) {
      case Form::square: break;
      case Form::power: return C * (p * std::pow(n, p) * cn);
      case Form::log: return C * cn;
    }
    return 2 * C * n * (n * cn);
  }
  bool discounted() const { return rho != 0; }
  // w(t) = exp(-rho t): the passes tabulate it at the RK4 stage times.
  double discount(double t) const { return std::exp(-rho * t); }
};

// The adjoints of the model's parameters that the sensitivities' reverse
// sweep accumulates (exact_gradient.hpp), of the parameters as the problems
// hold them: a = R - T and b = S - P of each game, 1/epsilon; sensitivities()
// (solve.cpp) turns them into the spec's.
struct ParameterAdjoint {
  double theta = 0, inv_eps = 0, gamma = 0, a0 = 0, b0 = 0, a1 = 0, b1 = 0, C1 = 0, C2 = 0;
  // Adds kb^T dg/d(a0, b0, a1, b1) for g = a(m) x + b(m) cx, where gb is kb's
  // weight on g: a = m a1 + (1-m) a0 and b alike.
  OTOC_INLINE void add_game(double gb, double x, double cx, double m, double cm) {
    a0 += gb * (cm * x), b0 += gb * (cm * cx), a1 += gb * (m * x), b1 += gb * (m * cx);
  }
  // Adds wL dL/d(C1, C2) for L = scale w (C1 r - C2 u^2).
  OTOC_INLINE void add_objective(double wL, double scale, double w, double r, double u) {
    C1 += wL * (scale * (w * r)), C2 -= wL * (scale * (w * (u * u)));
  }
};

// The incentive problem's parameters, in whichever coordinates it is solved.
struct IncentiveParameters {
  GameTerms terms;
  ControlGain gain;
  ObjectiveTerms objective;
  double theta, inv_eps, C1, C2, u_max;

  explicit IncentiveParameters(const ProblemSpec& s)
      : terms(s.game),
        gain(s.target),
        objective(s),
        theta(s.game.theta),
        inv_eps(1 / s.game.epsilon),
        C1(s.C1),
        C2(s.C2),
        u_max(s.u_max) {}
  // dL/du at discount weight w.
  OTOC_INLINE double dLdu(double u, double w) const { return w * (-2 * C2 * u); }
};

// The opinion problems' parameters (paper eq. 8), in either coordinates.
struct OpinionParameters {
  GameTerms terms;
  ObjectiveTerms objective;
  double theta, gamma, inv_eps, C1, C2;

  explicit OpinionParameters(const ProblemSpec& s)
      : terms(s.game),
        objective(s),
        theta(s.game.theta),
        gamma(s.game.gamma),
        inv_eps(1 / s.game.epsilon),
        C1(s.C1),
        C2(s.C2) {}
  OTOC_INLINE double dLdu(double u, double w) const { return w * (-C2 * u); }
};

// The terminal reward K n(T_f) and its gradient, in the problem's coordinates
// (a state without n, as the tests' one-dimensional problems have, has none).
template <class Problem, class S>
OTOC_INLINE inline S terminal_reward(const Problem& p, const Vec<S, Problem::nx>& y) {
  if constexpr (Problem::nx < 2)
    return S(0);
  else
    return p.objective.K * Problem::plain(y, 1);
}
template <class Problem>
OTOC_INLINE inline typename Problem::State terminal_gradient(const Problem& p,
                                                             const typename Problem::State& y) {
  if constexpr (Problem::nx < 2)
    return Problem::State::Zero();
  else
    return p.objective.K * Problem::plain_gradient(y, 1);
}

// Incentive (paper eq. 5): the planner shifts one payoff entry by u in [-u_max, u_max].
struct IncentiveProblem : PlainCoordinates<Eigen::Matrix<double, 2, 1>>, IncentiveParameters {
  static constexpr ProblemKind kind = ProblemKind::incentive;
  static constexpr int nx = 2;
  using State = Eigen::Matrix<double, 2, 1>;
  using Jacobian = Eigen::Matrix<double, 2, 2>;

  using IncentiveParameters::IncentiveParameters;

  template <class S>
  OTOC_INLINE Vec<S, 2> f(const Vec<S, 2>& y, S u) const {
    const S x = y[0], n = y[1];
    const S G = terms.g(x, 1.0 - x, n) + gain.w(x, n) * u;
    return {x * (1.0 - x) * G * inv_eps, n * (1.0 - n) * (-1.0 + (1 + theta) * x)};
  }
  OTOC_INLINE Jacobian dfdy(const State& y, double u) const {
    const double x = y[0], n = y[1];
    const double G = terms.g(x, 1 - x, n) + gain.w(x, n) * u;
    Jacobian J;
    J(0, 0) = ((1 - 2 * x) * G + x * (1 - x) * (terms.g_x(n) + gain.w_x(n) * u)) * inv_eps;
    J(0, 1) = x * (1 - x) * (terms.g_m(x, 1 - x) + gain.w_n(x) * u) * inv_eps;
    J(1, 0) = n * (1 - n) * (1 + theta);
    J(1, 1) = (1 - 2 * n) * (-1 + (1 + theta) * x);
    return J;
  }
  OTOC_INLINE State dfdu(const State& y, double) const {
    const double x = y[0], n = y[1];
    return {x * (1 - x) * gain.w(x, n) * inv_eps, 0};
  }
  // L at discount weight w = exp(-rho t) of the point's time (SPEC §8).
  template <class S>
  OTOC_INLINE S L(const Vec<S, 2>& y, S u, double w) const {
    return w * (objective.reward(C1, y[1]) - C2 * u * u);
  }
  OTOC_INLINE State dLdy(const State& y, double, double w) const {
    return {0, w * objective.slope(C1, y[1])};
  }
  OTOC_INLINE double dLdu(const State&, double u, double w) const {
    return IncentiveParameters::dLdu(u, w);
  }

  // The reverse sweep's partials at (y, u) (exact_gradient.hpp), formed
  // once per RK4 stage point with G and the gain shared, and applied to the
  // gradient's and the costate's vectors: dfdy's expressions, summed in the
  // generic sweep's order (the same bits).
  struct Point {
    double xx, xn, nx, nn;  // d/dx and d/dn of x', d/dx and d/dn of n'
    double xu, ln, lu;      // d/du of x', dL/dn, dL/du
  };
  OTOC_INLINE Point point(const State& y, double u, double wt) const {
    const double x = y[0], n = y[1];
    const double w = gain.w(x, n);
    const double G = terms.g(x, 1 - x, n) + w * u;
    return {((1 - 2 * x) * G + x * (1 - x) * (terms.g_x(n) + gain.w_x(n) * u)) * inv_eps,
            x * (1 - x) * (terms.g_m(x, 1 - x) + gain.w_n(x) * u) * inv_eps,
            n * (1 - n) * (1 + theta),
            (1 - 2 * n) * (-1 + (1 + theta) * x),
            x * (1 - x) * w * inv_eps,
            wt * objective.slope(C1, n),
            IncentiveParameters::dLdu(u, wt)};
  }
  // v^T df/dy + w dL/dy at the point, adding v^T df/du + w dL/du to ubar.
  OTOC_INLINE State apply(const Point& d, const State& v, double w, double& ubar) const {
    ubar += d.xu * v[0] + w * d.lu;  // df/du's second entry is 0
    return {d.xx * v[0] + d.nx * v[1], (w * d.ln + d.xn * v[0]) + d.nn * v[1]};
  }

  // Adds kb^T df/dp + wL dL/dp at (y, u) and discount weight w to bar.
  OTOC_INLINE void add_parameter_adjoint(const State& y, double u, double w, const State& kb,
                                         double wL, ParameterAdjoint& bar) const {
    const double x = y[0], n = y[1];
    const double c = kb[0] * (x * (1 - x));
    bar.inv_eps += c * (terms.g(x, 1 - x, n) + gain.w(x, n) * u);
    bar.add_game(c * inv_eps, x, 1 - x, n, 1 - n);
    bar.theta += kb[1] * (n * (1 - n) * x);
    bar.add_objective(wL, 1.0, w, objective.reward(1.0, n), u);
  }

  // phi = dH/du at u = 0; H is linear (C2 = 0) or concave (C2 > 0) in u.
  double switching_function(const State& y, const State& lambda) const {
    return lambda.dot(dfdu(y, 0));
  }
  double argmax_u(const State& y, const State& lambda, double w) const {
    return incentive_argmax(switching_function(y, lambda), C2, w, u_max);
  }
};

// What the two opinion problems share (paper eq. 8): x responds to opinion o,
// o relaxes towards n at rate gamma; L = (C1 n^2 - C2 u^2)/2.
struct OpinionBase : PlainCoordinates<Eigen::Matrix<double, 3, 1>>, OpinionParameters {
  static constexpr int nx = 3;
  using State = Eigen::Matrix<double, 3, 1>;
  using Jacobian = Eigen::Matrix<double, 3, 3>;

  using OpinionParameters::OpinionParameters;

  // The (x, n) rows, identical in both problems.
  template <class S>
  OTOC_INLINE void fill_xn(const Vec<S, 3>& y, Vec<S, 3>& out) const {
    const S x = y[0], n = y[1], o = y[2];
    out[0] = x * (1.0 - x) * terms.g(x, 1.0 - x, o) * inv_eps;
    out[1] = n * (1.0 - n) * (-1.0 + (1 + theta) * x);
  }
  // The non-zero partials of the (x, n) rows: d/dx and d/do of x', d/dx and
  // d/dn of n'; S = Pair forms them at two points at once.
  template <class S>
  struct XnPartialsOf {
    S xx, xo, nx, nn;
  };
  using XnPartials = XnPartialsOf<double>;
  template <class S>
  OTOC_INLINE XnPartialsOf<S> xn_partials(S x, S n, S o) const {
    return {((1 - 2 * x) * terms.g(x, 1 - x, o) + x * (1 - x) * terms.g_x(o)) * inv_eps,
            x * (1 - x) * terms.g_m(x, 1 - x) * inv_eps, n * (1 - n) * (1 + theta),
            (1 - 2 * n) * (-1 + (1 + theta) * x)};
  }
  OTOC_INLINE XnPartials xn_partials(const State& y) const { return xn_partials(y[0], y[1], y[2]); }
  OTOC_INLINE void fill_xn(const State& y, Jacobian& J) const {
    const XnPartials d = xn_partials(y);
    J.setZero();
    J(0, 0) = d.xx;
    J(0, 2) = d.xo;
    J(1, 0) = d.nx;
    J(1, 1) = d.nn;
  }
  // The exact gradient's reverse sweep (exact_gradient.hpp) forms these
  // partials once per RK4 stage point, point(y, u), and applies them to the
  // gradient's and the costate's vectors, apply(): only the Jacobian's
  // non-zeros, in dfdy's expressions (the same bits, so the gradient is the
  // generic sweep's bit for bit).
  struct Point {
    XnPartials xn;
    double on, oo, ou;  // d/dn, d/do and d/du of o'
    double n, lu;       // dL/dn / C1 (n for the paper's L), dL/du
    double w;           // the discount weight at the point
  };
  // dL/dn / C1 at weight w: w r'(n) / 2, which is n for r = n^2 and w = 1.
  OTOC_INLINE double half_slope(double n, double w) const {
    return w * (0.5 * objective.slope(1.0, n));
  }
  OTOC_INLINE void xn_point(const State& y, double w, Point& d) const {
    d.xn = xn_partials(y);
    d.n = half_slope(y[1], w);
    d.w = w;
  }
  // The same at two points, one per lane: the partials are off the sweep's
  // dependency chain, so forming two with one instruction stream halves
  // their share of its instructions.
  OTOC_INLINE void xn_points(const State& a, const State& b, double wa, double wb, Point& da,
                             Point& db) const {
    const XnPartialsOf<Pair> d = xn_partials(Pair{a[0], b[0]}, Pair{a[1], b[1]}, Pair{a[2], b[2]});
    da.xn = {d.xx[0], d.xo[0], d.nx[0], d.nn[0]};
    db.xn = {d.xx[1], d.xo[1], d.nx[1], d.nn[1]};
    da.n = half_slope(a[1], wa), db.n = half_slope(b[1], wb);
    da.w = wa, db.w = wb;
  }
  // v^T df/dy + w dL/dy at the point, adding v^T df/du + w dL/du to ubar.
  OTOC_INLINE State apply(const Point& d, const State& v, double w, double& ubar) const {
    ubar += d.ou * v[2] + w * d.lu;
    return {d.xn.xx * v[0] + d.xn.nx * v[1], d.xn.nn * v[1] + d.on * v[2] + w * C1 * d.n,
            d.xn.xo * v[0] + d.oo * v[2]};
  }
  // L at discount weight w = exp(-rho t) of the point's time (SPEC §8).
  template <class S>
  OTOC_INLINE S L(const Vec<S, 3>& y, S u, double w) const {
    return 0.5 * (w * (objective.reward(C1, y[1]) - C2 * u * u));
  }
  OTOC_INLINE State dLdy(const State& y, double, double w) const {
    return {0, w * (0.5 * objective.slope(C1, y[1])), 0};
  }
  OTOC_INLINE double dLdu(const State&, double u, double w) const {
    return OpinionParameters::dLdu(u, w);
  }
  // Adds kb^T df/dp + wL dL/dp at (y, u) and discount weight w to bar. Both
  // opinion problems' o' is -gamma (o - n) plus a term without a parameter.
  OTOC_INLINE void add_parameter_adjoint(const State& y, double u, double w, const State& kb,
                                         double wL, ParameterAdjoint& bar) const {
    const double x = y[0], n = y[1], o = y[2];
    const double c = kb[0] * (x * (1 - x));
    bar.inv_eps += c * terms.g(x, 1 - x, o);
    bar.add_game(c * inv_eps, x, 1 - x, o, 1 - o);
    bar.theta += kb[1] * (n * (1 - n) * x);
    bar.gamma -= kb[2] * (o - n);
    bar.add_objective(wL, 0.5, w, objective.reward(1.0, n), u);
  }
};

// Propaganda (paper eq. 9): u pushes opinion directly, o' = -gamma(o-n) + o(1-o)u, u free.
struct PropagandaProblem : OpinionBase {
  static constexpr ProblemKind kind = ProblemKind::propaganda;
  using OpinionBase::OpinionBase;

  template <class S>
  OTOC_INLINE Vec<S, 3> f(const Vec<S, 3>& y, S u) const {
    Vec<S, 3> out;
    fill_xn(y, out);
    const S n = y[1], o = y[2];
    out[2] = -gamma * (o - n) + o * (1.0 - o) * u;
    return out;
  }
  OTOC_INLINE double oo(const State& y, double u) const { return -gamma + (1 - 2 * y[2]) * u; }
  OTOC_INLINE Jacobian dfdy(const State& y, double u) const {
    Jacobian J;
    fill_xn(y, J);
    J(2, 1) = gamma;
    J(2, 2) = oo(y, u);
    return J;
  }
  OTOC_INLINE State dfdu(const State& y, double) const { return {0, 0, y[2] * (1 - y[2])}; }
  // The reverse sweep's partials at (y, u) (see OpinionBase::Point), and
  // the same point under another control: only o's row and dL/du change.
  OTOC_INLINE Point point(const State& y, double u, double w) const {
    Point d;
    xn_point(y, w, d);
    return with_control(d, y, u);
  }
  OTOC_INLINE std::array<Point, 2> points(const State& a, const State& b, double u, double wa,
                                          double wb) const {
    std::array<Point, 2> d;
    xn_points(a, b, wa, wb, d[0], d[1]);
    return {with_control(d[0], a, u), with_control(d[1], b, u)};
  }
  OTOC_INLINE Point with_control(Point d, const State& y, double u) const {
    d.on = gamma, d.oo = oo(y, u), d.ou = y[2] * (1 - y[2]), d.lu = dLdu(y, u, d.w);
    return d;
  }
  double argmax_u(const State& y, const State& lambda, double w) const {
    return lambda[2] * y[2] * (1 - y[2]) / (w * C2);
  }
};

// Awareness (paper eq. 10): u >= 0 speeds up opinion's relaxation to the truth.
struct AwarenessProblem : OpinionBase {
  static constexpr ProblemKind kind = ProblemKind::awareness;
  using OpinionBase::OpinionBase;

  template <class S>
  OTOC_INLINE Vec<S, 3> f(const Vec<S, 3>& y, S u) const {
    Vec<S, 3> out;
    fill_xn(y, out);
    out[2] = -(gamma + u) * (y[2] - y[1]);
    return out;
  }
  OTOC_INLINE Jacobian dfdy(const State& y, double u) const {
    Jacobian J;
    fill_xn(y, J);
    J(2, 1) = gamma + u;
    J(2, 2) = -(gamma + u);
    return J;
  }
  OTOC_INLINE State dfdu(const State& y, double) const { return {0, 0, -(y[2] - y[1])}; }
  // The reverse sweep's partials at (y, u) (see OpinionBase::Point), and
  // the same point under another control: only o's row and dL/du change.
  OTOC_INLINE Point point(const State& y, double u, double w) const {
    Point d;
    xn_point(y, w, d);
    d.ou = -(y[2] - y[1]);
    return with_control(d, y, u);
  }
  OTOC_INLINE std::array<Point, 2> points(const State& a, const State& b, double u, double wa,
                                          double wb) const {
    std::array<Point, 2> d;
    xn_points(a, b, wa, wb, d[0], d[1]);
    d[0].ou = -(a[2] - a[1]), d[1].ou = -(b[2] - b[1]);
    return {with_control(d[0], a, u), with_control(d[1], b, u)};
  }
  OTOC_INLINE Point with_control(Point d, const State& y, double u) const {
    d.on = gamma + u, d.oo = -(gamma + u), d.lu = dLdu(y, u, d.w);
    return d;
  }
  double argmax_u(const State& y, const State& lambda, double w) const {
    return std::max(0.0, -lambda[2] * (y[2] - y[1]) / (w * C2));
  }
};

// H at discount weight w (that of the point's time: 1 without a discount).
template <class Problem>
double hamiltonian(const Problem& p, const typename Problem::State& y,
                   const typename Problem::State& lambda, double u, double w) {
  return lambda.dot(p.f(y, u)) + p.L(y, u, w);
}

template <class Problem>
double dH_du(const Problem& p, const typename Problem::State& y,
             const typename Problem::State& lambda, double u, double w) {
  return lambda.dot(p.dfdu(y, u)) + p.dLdu(y, u, w);
}

}  // namespace otoc::detail
