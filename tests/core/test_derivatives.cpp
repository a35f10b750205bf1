// Every analytic Jacobian, control derivative and dL/dy against central finite
// differences at random interior points, and argmax_u H against sampled controls.
#include <doctest/doctest.h>

#include <random>

#include "logit_problems.hpp"

using namespace otoc;
using namespace otoc::detail;

namespace {

ProblemSpec random_spec(std::mt19937& rng, ProblemKind kind, PayoffEntry target) {
  std::uniform_real_distribution<double> pay(-3, 8), pos(0.2, 2);
  ProblemSpec s;
  s.problem = kind;
  s.game.A0 = {pay(rng), pay(rng), pay(rng), pay(rng)};
  s.game.A1 = {pay(rng), pay(rng), pay(rng), pay(rng)};
  s.game.theta = pos(rng);
  s.game.gamma = pos(rng);
  s.game.epsilon = pos(rng);
  s.C1 = pos(rng);
  s.C2 = pos(rng);
  s.u_max = pos(rng);
  s.target = target;
  return s;
}

// Random states: plain components in (0.05, 0.95); logit ones (xi, eta) far
// out too, where x(1-x) is 1e-9 and plain coordinates would have rounded.
template <class Problem>
typename Problem::State random_state(std::mt19937& rng) {
  std::uniform_real_distribution<double> unit(0.05, 0.95), far(-20, 20);
  typename Problem::State y;
  for (int i = 0; i < Problem::nx; ++i) y[i] = (Problem::logit && i < 2) ? far(rng) : unit(rng);
  return y;
}

template <class Problem>
void check_derivatives(const Problem& p, std::mt19937& rng) {
  using State = typename Problem::State;
  std::uniform_real_distribution<double> ctl(-2, 2);
  const double h = 1e-6;
  for (int trial = 0; trial < 20; ++trial) {
    const State y = random_state<Problem>(rng);
    const double u = ctl(rng);
    const auto J = p.dfdy(y, u);
    const State dL = p.dLdy(y, u);
    for (int j = 0; j < Problem::nx; ++j) {
      State yp = y, ym = y;
      yp[j] += h;
      ym[j] -= h;
      const State fd = (p.f(yp, u) - p.f(ym, u)) / (2 * h);
      for (int i = 0; i < Problem::nx; ++i)
        CHECK(J(i, j) == doctest::Approx(fd[i]).epsilon(1e-7).scale(1));
      CHECK(dL[j] == doctest::Approx((p.L(yp, u) - p.L(ym, u)) / (2 * h)).epsilon(1e-7).scale(1));
    }
    const State fu = (p.f(y, u + h) - p.f(y, u - h)) / (2 * h);
    const State dfdu = p.dfdu(y, u);
    for (int i = 0; i < Problem::nx; ++i)
      CHECK(dfdu[i] == doctest::Approx(fu[i]).epsilon(1e-7).scale(1));
    CHECK(p.dLdu(y, u) ==
          doctest::Approx((p.L(y, u + h) - p.L(y, u - h)) / (2 * h)).epsilon(1e-7).scale(1));
  }
}

// H(y, lambda, u*) >= H(y, lambda, v) for every admissible v sampled.
template <class Problem>
void check_argmax(const Problem& p, std::mt19937& rng, double lo, double hi) {
  using State = typename Problem::State;
  std::uniform_real_distribution<double> lam(-5, 5), v(lo, hi);
  for (int trial = 0; trial < 50; ++trial) {
    const State y = random_state<Problem>(rng);
    State l;
    for (int i = 0; i < Problem::nx; ++i) l[i] = lam(rng);
    const double us = p.argmax_u(y, l);
    CHECK(us >= lo);
    CHECK(us <= hi);
    const double Hs = hamiltonian(p, y, l, us);
    for (int k = 0; k < 50; ++k) CHECK(Hs >= hamiltonian(p, y, l, v(rng)) - 1e-12);
  }
}

}  // namespace

TEST_CASE("incentive Jacobians match finite differences for every control target") {
  std::mt19937 rng(1);
  for (int t = 0; t < 8; ++t) {
    CAPTURE(t);
    check_derivatives(IncentiveProblem(random_spec(rng, ProblemKind::incentive, PayoffEntry(t))),
                      rng);
  }
}

TEST_CASE("control gain w is dg/du for every target") {
  // Shift the named payoff entry by du and difference g directly.
  std::mt19937 rng(2);
  for (int t = 0; t < 8; ++t) {
    ProblemSpec s = random_spec(rng, ProblemKind::incentive, PayoffEntry(t));
    const double x = 0.3, n = 0.6, du = 1e-6;
    Game shifted = s.game;
    double* entry[] = {&shifted.A0.R, &shifted.A0.S, &shifted.A0.T, &shifted.A0.P,
                       &shifted.A1.R, &shifted.A1.S, &shifted.A1.T, &shifted.A1.P};
    *entry[t] += du;
    const double dg = (GameTerms(shifted).g(x, 1 - x, n) - GameTerms(s.game).g(x, 1 - x, n)) / du;
    CHECK(ControlGain(PayoffEntry(t)).w(x, n) == doctest::Approx(dg).epsilon(1e-6));
  }
}

TEST_CASE("opinion problem Jacobians match finite differences") {
  std::mt19937 rng(3);
  for (int rep = 0; rep < 4; ++rep) {
    check_derivatives(PropagandaProblem(random_spec(rng, ProblemKind::propaganda, PayoffEntry::R0)),
                      rng);
    check_derivatives(AwarenessProblem(random_spec(rng, ProblemKind::awareness, PayoffEntry::R0)),
                      rng);
  }
}

TEST_CASE("argmax_u H is the pointwise maximiser over admissible controls") {
  std::mt19937 rng(4);
  ProblemSpec s = random_spec(rng, ProblemKind::incentive, PayoffEntry::R0);
  s.C2 = 0;
  check_argmax(IncentiveProblem(s), rng, -s.u_max, s.u_max);  // bang-bang
  s.C2 = 0.3;
  check_argmax(IncentiveProblem(s), rng, -s.u_max, s.u_max);  // clamped quadratic
  check_argmax(PropagandaProblem(random_spec(rng, ProblemKind::propaganda, PayoffEntry::R0)), rng,
               -50, 50);
  check_argmax(AwarenessProblem(random_spec(rng, ProblemKind::awareness, PayoffEntry::R0)), rng, 0,
               50);
}

TEST_CASE("bang-bang incentive takes +u_max where the switching function is zero") {
  ProblemSpec s;
  s.C2 = 0;
  s.u_max = 0.7;
  const IncentiveProblem p(s);
  CHECK(p.argmax_u({0.5, 0.5}, {0.0, 1.0}) == 0.7);
  CHECK(p.argmax_u({0.5, 0.5}, {-1.0, 0.0}) == -0.7);
}

TEST_CASE("logit-coordinate problems: Jacobians, argmax, and the same H as plain") {
  std::mt19937 rng(5);
  for (int t = 0; t < 8; ++t)
    check_derivatives(IncentiveLogit(random_spec(rng, ProblemKind::incentive, PayoffEntry(t))),
                      rng);
  for (int rep = 0; rep < 4; ++rep) {
    check_derivatives(PropagandaLogit(random_spec(rng, ProblemKind::propaganda, PayoffEntry::R0)),
                      rng);
    check_derivatives(AwarenessLogit(random_spec(rng, ProblemKind::awareness, PayoffEntry::R0)),
                      rng);
  }
  ProblemSpec s = random_spec(rng, ProblemKind::incentive, PayoffEntry::R0);
  s.C2 = 0;
  check_argmax(IncentiveLogit(s), rng, -s.u_max, s.u_max);
  check_argmax(AwarenessLogit(random_spec(rng, ProblemKind::awareness, PayoffEntry::R0)), rng, 0,
               50);

  // H is coordinate-free: with lambda_z = lambda_y dy/dz, the Hamiltonians
  // agree, and so do u* and the switching function.
  const ProblemSpec a = random_spec(rng, ProblemKind::awareness, PayoffEntry::R0);
  const AwarenessProblem plain(a);
  const AwarenessLogit logit(a);
  const Eigen::Vector3d y{0.3, 0.7, 0.4}, ly{1.5, -2.0, 0.7};
  const Eigen::Vector3d z = AwarenessLogit::from_plain(y);
  const Eigen::Vector3d lz{ly[0] * 0.3 * 0.7, ly[1] * 0.7 * 0.3, ly[2]};
  for (double u : {0.0, 0.5, 3.0})
    CHECK(hamiltonian(logit, z, lz, u) ==
          doctest::Approx(hamiltonian(plain, y, ly, u)).epsilon(1e-12));
  CHECK(logit.argmax_u(z, lz) == doctest::Approx(plain.argmax_u(y, ly)).epsilon(1e-12));
}
