// The feedback-evolving game of SPEC §1: payoff differences and their derivatives.
#pragma once

#include <cmath>

#include "otoc/spec.hpp"

// On the problems' f, L and their derivatives: the reverse sweep calls them
// at every RK4 stage, and at -O2 GCC kept the Jacobians out of line (a call
// and a 3x3 zero-fill per stage, a quarter of the sweep's instructions).
#define OTOC_INLINE [[gnu::always_inline]]

namespace otoc::detail {

// Two doubles in one SSE2 register (GCC's vector extension), for the reverse
// sweep's partials at two points at once. Its arithmetic is lane by lane
// IEEE double, so code templated on the scalar computes in each lane the
// bits its double instantiation computes.
using Pair = double __attribute__((vector_size(16)));

// a = R - T and b = S - P of the two payoff matrices. The game at environment
// (or opinion) m is A_m = m*A1 + (1-m)*A0, so a(m), b(m) are linear in m.
struct GameTerms {
  double a0, b0, a1, b1;

  explicit GameTerms(const Game& g)
      : a0(g.A0.R - g.A0.T), b0(g.A0.S - g.A0.P), a1(g.A1.R - g.A1.T), b1(g.A1.S - g.A1.P) {}

  // Templated on the scalar (double, or std::complex<double> for the tests'
  // complex-step check); the double instantiation is the code the solver runs.
  template <class S>
  S a(S m) const {
    return m * a1 + (1.0 - m) * a0;
  }
  template <class S>
  S b(S m) const {
    return m * b1 + (1.0 - m) * b0;
  }
  // Fitness of C minus fitness of D; `one_minus_x` is passed so that callers
  // that know 1-x more accurately than by subtraction (logit coordinates) can say so.
  template <class S>
  S g(S x, S one_minus_x, S m) const {
    return a(m) * x + b(m) * one_minus_x;
  }
  template <class S>
  S g_x(S m) const {
    return a(m) - b(m);
  }
  template <class S>
  S g_m(S x, S one_minus_x) const {
    return (a1 - a0) * x + (b1 - b0) * one_minus_x;
  }
};

// dg/du when the control shifts one payoff entry by u (SPEC §2.1), written as
// sign * (n or 1-n) * (x or 1-x) so that its partial derivatives follow at once.
struct ControlGain {
  double sign;  // +1 for R and S (they raise the C payoff), -1 for T and P
  bool uses_n;  // entries of A1 are weighted by n, entries of A0 by 1-n
  bool uses_x;  // entries of the C column (R, T) meet cooperators, weight x

  explicit ControlGain(PayoffEntry e)
      : sign(e == PayoffEntry::R0 || e == PayoffEntry::S0 || e == PayoffEntry::R1 ||
                     e == PayoffEntry::S1
                 ? 1.0
                 : -1.0),
        uses_n(e == PayoffEntry::R1 || e == PayoffEntry::S1 || e == PayoffEntry::T1 ||
               e == PayoffEntry::P1),
        uses_x(e == PayoffEntry::R0 || e == PayoffEntry::T0 || e == PayoffEntry::R1 ||
               e == PayoffEntry::T1) {}

  // `cx` = 1 - x and `cn` = 1 - n, passed by callers that know them better
  // than subtraction does (logit coordinates).
  template <class S>
  S w(S x, S cx, S n, S cn) const {
    return sign * (uses_n ? n : cn) * (uses_x ? x : cx);
  }
  double w_x(double n, double cn) const { return sign * (uses_n ? n : cn) * (uses_x ? 1.0 : -1.0); }
  double w_n(double x, double cx) const { return sign * (uses_n ? 1.0 : -1.0) * (uses_x ? x : cx); }
  template <class S>
  S w(S x, S n) const {
    return w(x, 1.0 - x, n, 1.0 - n);
  }
  double w_x(double n) const { return w_x(n, 1 - n); }
  double w_n(double x) const { return w_n(x, 1 - x); }
};

// Numerically stable logistic function; sigmoid(-z) = 1 - sigmoid(z) exactly
// where subtraction would round it to 0.
inline double sigmoid(double z) {
  if (z >= 0) return 1 / (1 + std::exp(-z));
  const double e = std::exp(z);
  return e / (1 + e);
}
inline double logit(double p) { return std::log(p) - std::log1p(-p); }

// The nearest double strictly inside (0, 1): a state that is 1 - 1e-20 is
// reported as 1 - 2^-53 rather than rounded onto the boundary.
inline double open_unit(double p) {
  constexpr double lo = 4.9406564584124654e-324, hi = 1 - 0x1p-53;
  return p < lo ? lo : (p > hi ? hi : p);
}

}  // namespace otoc::detail
