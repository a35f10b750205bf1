// Convergence orders of the forward, backward and simulation integrators, and
// the time grid.
#include <doctest/doctest.h>

#include <cmath>

#include "otoc/evaluate.hpp"
#include "otoc/solver.hpp"
#include "passes.hpp"
#include "simulate.hpp"

using namespace otoc;
using namespace otoc::detail;

namespace {

// With R = T and S = P the game is neutral (g = 0): x stays at x0 and n is
// logistic, n(t) = sigma(c t + s0), c = -1 + (1+theta) x0, with
// J = C1 * int_0^T n^2 dt = (C1/c) [ln(1 + e^s) - sigma(s)] from s0 to s0 + cT.
struct Logistic {
  double x0 = 0.8, n0 = 0.2, theta = 0.5, T = 10, C1 = 1;
  double c() const { return -1 + (1 + theta) * x0; }
  double s(double t) const { return std::log(n0 / (1 - n0)) + c() * t; }
  static double sigma(double z) { return 1 / (1 + std::exp(-z)); }
  double n(double t) const { return sigma(s(t)); }
  double J() const {
    auto F = [](double z) { return std::log1p(std::exp(z)) - sigma(z); };
    return C1 / c() * (F(s(T)) - F(s(0)));
  }
  ProblemSpec spec(double dt) const {
    ProblemSpec p;
    p.problem = ProblemKind::incentive;
    p.game.A0 = {2, 1, 2, 1};
    p.game.A1 = {2, 1, 2, 1};
    p.game.theta = theta;
    p.initial = {x0, n0, 0.5};
    p.horizon = T;
    p.C1 = C1;
    p.solver.dt = dt;
    return p;
  }
};

double order(double e_coarse, double e_fine) { return std::log2(e_coarse / e_fine); }

}  // namespace

TEST_CASE("forward RK4 is fourth order in the state and in J") {
  const Logistic exact;
  double prev_n = 0, prev_J = 0;
  for (double dt : {0.4, 0.2, 0.1}) {
    const ProblemSpec spec = exact.spec(dt);
    const long N = grid_intervals(spec.horizon, dt);
    Passes<IncentiveProblem> passes(IncentiveProblem(spec), {exact.x0, exact.n0}, dt, N);
    const std::vector<double> u(N, 0.0);
    const double J = passes.forward(u);
    const double err_n = std::abs(passes.state_at(N)[1] - exact.n(exact.T));
    const double err_J = std::abs(J - exact.J());
    CHECK(passes.state_at(N)[0] == exact.x0);  // neutral game: x never moves
    if (prev_n > 0) {
      CAPTURE(dt);
      CHECK(order(prev_n, err_n) == doctest::Approx(4).epsilon(0.06));
      CHECK(order(prev_J, err_J) == doctest::Approx(4).epsilon(0.06));
    }
    prev_n = err_n, prev_J = err_J;
  }
}

TEST_CASE("backward costate RK4 converges at fourth order") {
  // No closed form: compare lambda(0) against a run at dt/16 and take ratios.
  ProblemSpec spec;
  spec.problem = ProblemKind::propaganda;
  spec.game.A0 = {4.5, 4, 3, 3};
  spec.initial = {0.5, 0.3, 0.3};
  spec.horizon = 10;
  spec.C2 = 1;
  auto lambda0 = [&](double dt) {
    const long N = grid_intervals(spec.horizon, dt);
    PropagandaProblem p(spec);
    Passes<PropagandaProblem> passes(p, {0.5, 0.3, 0.3}, dt, N);
    const std::vector<double> u(N, 0.0);
    passes.forward(u);
    passes.backward(u);
    return passes.costate_at(0);
  };
  const auto reference = lambda0(0.2 / 16);
  const double e1 = (lambda0(0.2) - reference).norm(), e2 = (lambda0(0.1) - reference).norm();
  CHECK(order(e1, e2) == doctest::Approx(4).epsilon(0.1));
}

TEST_CASE("logit-coordinate simulation is fourth order and agrees with the plain RK4") {
  const Logistic exact;
  double prev = 0;
  for (double dt : {0.4, 0.2, 0.1}) {
    SimulationSpec s;
    s.model = ModelKind::game;
    s.game = exact.spec(dt).game;
    s.initial = {exact.x0, exact.n0, 0.5};
    s.horizon = exact.T;
    s.dt = dt;
    const double err = std::abs(simulate(s).trajectory.n.back() - exact.n(exact.T));
    if (prev > 0) CHECK(order(prev, err) == doctest::Approx(4).epsilon(0.06));
    prev = err;
  }
}

TEST_CASE("grid times are i*dt, never accumulated") {
  SimulationSpec s;
  s.game.A0 = {4.5, 4, 3, 3};
  s.initial = {0.5, 0.3, 0.3};
  s.horizon = 100;
  s.dt = 0.01;
  const auto t = simulate(s).trajectory.t;
  REQUIRE(t.size() == 10001);
  for (std::size_t i = 0; i < t.size(); ++i) REQUIRE(t[i] == static_cast<double>(i) * 0.01);
}

TEST_CASE("grid_intervals accepts decimal multiples and rejects the rest") {
  CHECK(grid_intervals(100, 0.01) == 10000);
  CHECK(grid_intervals(50, 0.01) == 5000);
  CHECK(grid_intervals(0.3, 0.1) == 3);
  CHECK(grid_intervals(1, 0.3) == -1);
  CHECK(grid_intervals(-1, 0.1) == -1);
  CHECK(grid_intervals(1, 0) == -1);
}
