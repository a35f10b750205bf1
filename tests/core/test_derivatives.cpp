// Every problem type of the one list (problem_types.hpp) against itself: its
// analytic Jacobians, control derivatives and dL/dy against central
// differences, argmax_u H against sampled admissible controls, and each logit
// type against its plain counterpart. The checks are templates applied to the
// list, so a new type is checked by adding it there (problem_factory.hpp).
#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <utility>

#include "problem_factory.hpp"

using namespace otoc;
using namespace otoc::detail;
using test::LogitProblemTypes;
using test::ProblemTypes;

TEST_CASE_TEMPLATE_DEFINE("f and L: analytic derivatives match central differences", P,
                          derivatives) {
  using State = typename P::State;
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> ctl(-2, 2), weight(0.2, 1);
  const double h = 1e-6;
  for (const ProblemSpec& spec : test::sample_specs(P::kind, rng)) {
    CAPTURE(name(spec.target));
    CAPTURE(test::objective_text(spec));
    const P p(spec);
    for (int trial = 0; trial < 10; ++trial) {
      const State y = test::random_state<P>(rng);
      const double u = ctl(rng), w = weight(rng);
      const auto J = p.dfdy(y, u);
      const State dL = p.dLdy(y, u, w);
      for (int j = 0; j < P::nx; ++j) {
        State yp = y, ym = y;
        yp[j] += h;
        ym[j] -= h;
        const State fd = (p.f(yp, u) - p.f(ym, u)) / (2 * h);
        for (int i = 0; i < P::nx; ++i)
          CHECK(J(i, j) == doctest::Approx(fd[i]).epsilon(1e-7).scale(1));
        CHECK(dL[j] ==
              doctest::Approx((p.L(yp, u, w) - p.L(ym, u, w)) / (2 * h)).epsilon(1e-7).scale(1));
      }
      const State fu = (p.f(y, u + h) - p.f(y, u - h)) / (2 * h);
      const State dfdu = p.dfdu(y, u);
      for (int i = 0; i < P::nx; ++i)
        CHECK(dfdu[i] == doctest::Approx(fu[i]).epsilon(1e-7).scale(1));
      CHECK(
          p.dLdu(y, u, w) ==
          doctest::Approx((p.L(y, u + h, w) - p.L(y, u - h, w)) / (2 * h)).epsilon(1e-7).scale(1));
    }
  }
}
TEST_CASE_TEMPLATE_APPLY(derivatives, ProblemTypes);

TEST_CASE_TEMPLATE_DEFINE("argmax_u H is the maximiser over the admissible controls", P, argmax) {
  using State = typename P::State;
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> weight(0.2, 1);
  for (const ProblemSpec& spec : test::sample_specs(P::kind, rng)) {
    CAPTURE(spec.C2);
    CAPTURE(test::objective_text(spec));
    const P p(spec);
    const ControlBounds bounds = test::sampled_bounds(spec);
    std::uniform_real_distribution<double> v(bounds.lo, bounds.hi);
    for (int trial = 0; trial < 20; ++trial) {
      const State y = test::random_state<P>(rng);
      const State l = test::random_costate<P>(rng);
      // The discount weight of the point's time (1 at t = 0 or without a discount).
      const double w = trial == 0 ? 1.0 : weight(rng);
      const double us = p.argmax_u(y, l, w);
      CHECK(us >= bounds.lo);
      CHECK(us <= bounds.hi);
      const double Hs = hamiltonian(p, y, l, us, w);
      for (int k = 0; k < 30; ++k) CHECK(Hs >= hamiltonian(p, y, l, v(rng), w) - 1e-12);
      for (double edge : {bounds.lo, bounds.hi}) CHECK(Hs >= hamiltonian(p, y, l, edge, w) - 1e-12);
      // Inside the bounds the maximiser is a stationary point of H.
      if (us > bounds.lo && us < bounds.hi)
        CHECK(dH_du(p, y, l, us, w) == doctest::Approx(0).scale(1 + std::abs(us)).epsilon(1e-12));
      if constexpr (requires { p.switching_function(y, l); })
        CHECK(p.switching_function(y, l) == dH_du(p, y, l, 0.0, w));
    }
  }
}
TEST_CASE_TEMPLATE_APPLY(argmax, ProblemTypes);

TEST_CASE_TEMPLATE_DEFINE("logit coordinates: the same L, H and u* as plain", P, coordinate_free) {
  // H is coordinate-free: with lambda_z = lambda_y dy/dz, where dx/dxi =
  // x(1-x) and dn/deta = n(1-n), the Hamiltonians agree, and so do u* and dH/du.
  using Plain = ProblemType<P::kind, false>;
  static_assert(P::logit && !Plain::logit);
  std::mt19937 rng(3);
  for (const ProblemSpec& spec : test::sample_specs(P::kind, rng)) {
    const P logit(spec);
    const Plain plain(spec);
    for (int trial = 0; trial < 10; ++trial) {
      const auto y = test::random_state<Plain>(rng);
      const auto ly = test::random_costate<Plain>(rng);
      const auto z = P::from_plain(y);
      auto lz = ly;
      lz[0] *= y[0] * (1 - y[0]);
      lz[1] *= y[1] * (1 - y[1]);
      CHECK(P::to_plain(z).isApprox(y, 1e-15));
      const double w = 0.75;
      for (double u : {0.0, 0.5, 3.0}) {
        CHECK(logit.L(z, u, w) == doctest::Approx(plain.L(y, u, w)).epsilon(1e-13));
        CHECK(hamiltonian(logit, z, lz, u, w) ==
              doctest::Approx(hamiltonian(plain, y, ly, u, w)).epsilon(1e-12).scale(1));
        CHECK(dH_du(logit, z, lz, u, w) ==
              doctest::Approx(dH_du(plain, y, ly, u, w)).epsilon(1e-12).scale(1));
      }
      CHECK(logit.argmax_u(z, lz, w) ==
            doctest::Approx(plain.argmax_u(y, ly, w)).epsilon(1e-11).scale(1));
      // The terminal reward and the plain components, in either coordinates.
      CHECK(detail::terminal_reward(logit, z) ==
            doctest::Approx(detail::terminal_reward(plain, y)).epsilon(1e-14));
      for (int k = 0; k < P::nx; ++k) {
        CHECK(P::plain(z, k) == doctest::Approx(y[k]).epsilon(1e-15));
        // The chain rule: d(plain k)/dz = d(plain k)/dy dy/dz.
        const auto gz = P::plain_gradient(z, k), gy = Plain::plain_gradient(y, k);
        const double dydz = k < 2 ? y[k] * (1 - y[k]) : 1.0;
        CHECK(gz[k] == doctest::Approx(gy[k] * dydz).epsilon(1e-14));
      }
    }
  }
}
TEST_CASE_TEMPLATE_APPLY(coordinate_free, LogitProblemTypes);

TEST_CASE("with_problem hands every kind, in each coordinates, to its type") {
  for (ProblemKind kind : kProblemKinds)
    for (bool logit : {false, true}) {
      CAPTURE(name(kind));
      CAPTURE(logit);
      const auto [k, l] = with_problem(default_spec(kind), logit, [](const auto& p) {
        using P = std::decay_t<decltype(p)>;
        return std::pair(P::kind, P::logit);
      });
      CHECK(k == kind);
      CHECK(l == logit);
    }
}

TEST_CASE("control gain w is dg/du for every target") {
  // Shift the named payoff entry by du and difference g directly.
  std::mt19937 rng(4);
  for (const ProblemSpec& s : test::sample_specs(ProblemKind::incentive, rng)) {
    const double x = 0.3, n = 0.6, du = 1e-6;
    Game shifted = s.game;
    double* entry[] = {&shifted.A0.R, &shifted.A0.S, &shifted.A0.T, &shifted.A0.P,
                       &shifted.A1.R, &shifted.A1.S, &shifted.A1.T, &shifted.A1.P};
    *entry[static_cast<int>(s.target)] += du;
    const double dg = (GameTerms(shifted).g(x, 1 - x, n) - GameTerms(s.game).g(x, 1 - x, n)) / du;
    CHECK(ControlGain(s.target).w(x, n) == doctest::Approx(dg).epsilon(1e-6));
  }
}

TEST_CASE("bang-bang incentive takes +u_max where the switching function is zero") {
  ProblemSpec s = default_spec(ProblemKind::incentive);
  s.u_max = 0.7;
  const IncentiveProblem p(s);
  CHECK(p.argmax_u({0.5, 0.5}, {0.0, 1.0}, 1.0) == 0.7);
  CHECK(p.argmax_u({0.5, 0.5}, {-1.0, 0.0}, 1.0) == -0.7);
}
