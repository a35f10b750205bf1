// Convergence orders of the forward, backward and simulation integrators,
// simulation as the solver's own forward pass, and the time grid.
#include <doctest/doctest.h>

#include <cmath>
#include <string>

#include "otoc/evaluate.hpp"
#include "otoc/solver.hpp"
#include "otoc/validate.hpp"
#include "passes.hpp"
#include "problems.hpp"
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
    ProblemSpec p = default_spec(ProblemKind::incentive);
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
    const long N = validated_grid(spec).intervals;
    Passes<IncentiveProblem> passes(IncentiveProblem(spec), {exact.x0, exact.n0}, dt, N);
    const std::vector<double> u(N, 0.0);
    const double J = passes.forward(u);
    const double err_n = std::abs(passes.state_at(N)[1] - exact.n(exact.T));
    const double err_J = std::abs(J - exact.J());
    CHECK(passes.state_at(N)[0] == exact.x0);  // neutral game: x never moves
    REQUIRE(err_n > 0);  // an order needs errors: plain RK4 is not exact on n' = c n(1-n)
    REQUIRE(err_J > 0);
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
  ProblemSpec spec = default_spec(ProblemKind::propaganda);
  spec.game.A0 = {4.5, 4, 3, 3};
  spec.initial = {0.5, 0.3, 0.3};
  spec.horizon = 10;
  auto lambda0 = [&](double dt) {
    spec.solver.dt = dt;
    const long N = validated_grid(spec).intervals;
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
  // A V2 game, in which x and n both move (in a neutral game the logit
  // integration is exact and there would be no order to see). No closed form:
  // the reference is the simulation at a sixteenth of the finest dt. The plain
  // RK4 is the solver's forward pass at u = 0 in plain coordinates.
  SimulationSpec sim;
  sim.game.A0 = {4.5, 4, 3, 3};
  sim.initial = {0.5, 0.3, 0.5};
  sim.horizon = 10;
  auto logit_end = [&](double dt) {
    sim.dt = dt;
    const Trajectory tr = simulate(sim).trajectory;
    return Eigen::Vector2d(tr.x.back(), tr.n.back());
  };
  auto plain_end = [&](double dt) {
    ProblemSpec p = default_spec(ProblemKind::incentive);
    p.game = sim.game;
    p.initial = sim.initial;
    p.horizon = sim.horizon;
    p.solver.dt = dt;
    const Grid grid = validated_grid(p);
    Passes<IncentiveProblem> passes(IncentiveProblem(p), {p.initial.x, p.initial.n}, grid.dt,
                                    grid.intervals);
    passes.forward(std::vector<double>(grid.intervals, 0.0));
    return Eigen::Vector2d(passes.state_at(grid.intervals));
  };
  const Eigen::Vector2d reference = logit_end(0.1 / 16);
  double prev_logit = 0, prev_plain = 0;
  for (double dt : {0.4, 0.2, 0.1}) {
    CAPTURE(dt);
    const double e_logit = (logit_end(dt) - reference).norm();
    const double e_plain = (plain_end(dt) - reference).norm();
    REQUIRE(e_logit > 0);
    REQUIRE(e_plain > 0);
    if (prev_logit > 0) {
      CHECK(order(prev_logit, e_logit) == doctest::Approx(4).epsilon(0.1));
      CHECK(order(prev_plain, e_plain) == doctest::Approx(4).epsilon(0.1));
    }
    prev_logit = e_logit, prev_plain = e_plain;
  }
  // Two discretisations of one solution: at the reference dt they agree far
  // below the errors measured above (2e-9 at dt = 0.1; 4e-15 here).
  CHECK((plain_end(0.1 / 16) - reference).norm() < 1e-12);
}

TEST_CASE("simulation is the solver's logit forward pass, bit for bit") {
  // One copy of each equation: a simulation under a fixed control integrates
  // the same problem type and pass as a logit solve whose u_0 is that control.
  for (ProblemKind kind : kProblemKinds) {
    CAPTURE(name(kind));
    ProblemSpec problem = default_spec(kind);
    problem.game.A0 = {7, 4, 3, 3};
    problem.initial = {0.5, 0.3, 0.3};
    problem.horizon = 20;
    problem.target = PayoffEntry::T1;
    problem.solver.iterations = 0;
    problem.solver.coordinates = Coordinates::logit;
    const long N = validated_grid(problem).intervals;
    std::vector<double> u(N);
    for (long i = 0; i < N; ++i) u[i] = 0.5 + 0.4 * std::sin(0.01 * static_cast<double>(i));
    problem.solver.initial_guess = {GuessKind::values, 0, u, std::nullopt, {}, std::nullopt};

    SimulationSpec sim;
    sim.model = model_of(kind);
    sim.game = problem.game;
    sim.initial = problem.initial;
    sim.horizon = problem.horizon;
    sim.dt = problem.solver.dt;
    sim.control = FixedControl{kind, problem.target, u};
    const Trajectory s = simulate(sim).trajectory;
    const Trajectory p = solve(problem).trajectory;
    CHECK(s.t == p.t);
    CHECK(s.x == p.x);
    CHECK(s.n == p.n);
    CHECK(s.o == p.o);
  }
}

TEST_CASE("a fixed control that breaks the state is an error naming /control/values") {
  auto error = [](const SimulationSpec& s) -> std::string {
    try {
      simulate(s);
    } catch (const InvalidSpec& e) {
      REQUIRE(e.errors().size() == 1);
      CHECK(e.errors()[0].pointer == "/control/values");
      return e.errors()[0].message;
    }
    return "no error";
  };
  SimulationSpec s;
  s.model = ModelKind::opinion;
  s.game.A0 = {4.5, 4, 3, 3};
  s.initial = {0.5, 0.3, 0.3};
  s.horizon = 1;
  // o(1-o)u overshoots (0, 1) once u dt/2 is far above RK4's stability limit.
  s.control = FixedControl{ProblemKind::propaganda, PayoffEntry::R0, std::vector<double>(100, 1e4)};
  CHECK(error(s).find("opinion o out of (0, 1) at t = 0.01") != std::string::npos);
  // A control near the largest double overflows the logit of x.
  s.model = ModelKind::game;
  s.control =
      FixedControl{ProblemKind::incentive, PayoffEntry::R0, std::vector<double>(100, 1e308)};
  CHECK(error(s).find("logit overflows at t = 0.01") != std::string::npos);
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
