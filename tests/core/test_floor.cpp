// A floor under the resource (SPEC §8): the augmented-Lagrangian solve
// against independent checks. The derivative of a function of the half-grid
// states (what the floor adds to J) against complex step for every problem
// type; and on fig4a's problem (coarsened to dt = 0.05 to keep the suite
// short) the returned control re-simulated, the KKT conditions recomputed
// here from the control and the multipliers, the price against central
// differences of re-solved optima, a vanishing floor against the
// unconstrained optimum, and an unholdable floor.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "exact_gradient.hpp"
#include "helpers.hpp"
#include "hill_climb.hpp"
#include "otoc/solver.hpp"
#include "passes.hpp"
#include "problem_factory.hpp"
#include "problem_types.hpp"

using namespace otoc;
using namespace otoc::detail;
using test::ProblemTypes;

namespace {

using Complex = std::complex<double>;

// sum_j a_j plain_n(y_j): a function of the half-grid states, by a complex
// forward pass that follows Passes::forward's RK4 half-steps.
template <class P, class S>
S half_grid_sum(const P& p, Vec<S, P::nx> y, const std::vector<S>& u, double dt,
                const std::vector<double>& a) {
  const double h = 0.5 * dt;
  S sum = a[0] * P::plain(y, 1);
  for (std::size_t i = 0; i < u.size(); ++i)
    for (int s = 1; s <= 2; ++s) {
      const auto k1 = p.f(y, u[i]), y2 = (y + 0.5 * h * k1).eval();
      const auto k2 = p.f(y2, u[i]), y3 = (y + 0.5 * h * k2).eval();
      const auto k3 = p.f(y3, u[i]), y4 = (y + h * k3).eval();
      const auto k4 = p.f(y4, u[i]);
      y += (h / 6) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      sum += a[2 * i + s] * P::plain(y, 1);
    }
  return sum;
}

ProblemSpec fig4a(double n_min) {
  ProblemSpec s = test::preset_spec("fig4a");
  s.solver.method = SolverMethod::lbfgsb;
  s.solver.dt = 0.05;
  s.after_horizon = 0;
  s.solver.iterations = 2000;
  if (n_min > 0) s.constraints = Constraints{.n_min = n_min, .n_min_max = false, .x_min = {}};
  return s;
}

}  // namespace

// The reverse sweep with a state term: d/du of J + sum_j a_j n_j with J's
// weight w, against complex step (J's part is the complex-step test's own).
TEST_CASE_TEMPLATE_DEFINE("state terms in the exact gradient equal complex step to 1e-12", P,
                          state_terms) {
  using State = typename P::State;
  std::mt19937 rng(25);
  const long N = 16;
  const double dt = 0.05;
  int checked = 0;
  for (const ProblemSpec& spec : test::sample_specs(P::kind, rng)) {
    const P p(spec);
    const ControlBounds b = test::sampled_bounds(spec);
    std::uniform_real_distribution<double> ctl(std::max(b.lo, -2.0), std::min(b.hi, 2.0)),
        coef(-1, 1);
    const State y0 = test::random_state<P>(rng);
    std::vector<double> u(N), a(2 * N + 1);
    for (double& ui : u) ui = ctl(rng);
    for (double& aj : a) aj = coef(rng);
    Passes<P> passes(p, y0, dt, N);
    if (!std::isfinite(passes.forward(u))) continue;
    std::vector<State> terms(2 * N + 1);
    for (long j = 0; j <= 2 * N; ++j) terms[j] = a[j] * P::plain_gradient(passes.half_grid()[j], 1);
    std::vector<double> g(N), gJ(N);
    exact_gradient(passes, u, g, nullptr, nullptr, StateTerms<State>{&terms, 0.0});
    double scale = 0, err = 0;
    for (long k = 0; k < N; ++k) {
      std::vector<Complex> uc(u.begin(), u.end());
      uc[k] += Complex(0, 1e-30);
      const double cs =
          half_grid_sum<P, Complex>(p, y0.template cast<Complex>(), uc, dt, a).imag() / 1e-30;
      scale = std::max(scale, std::abs(cs));
      err = std::max(err, std::abs(g[k] - cs));
    }
    CHECK(err <= 1e-12 * scale);
    // Weight 1 adds J's gradient: the sum's gradient is the two's.
    exact_gradient(passes, u, gJ);
    std::vector<double> both(N);
    exact_gradient(passes, u, both, nullptr, nullptr, StateTerms<State>{&terms, 1.0});
    for (long k = 0; k < N; ++k)
      CHECK(both[k] == doctest::Approx(gJ[k] + g[k]).epsilon(1e-13).scale(1));
    ++checked;
  }
  CHECK(checked >= 6);
}
TEST_CASE_TEMPLATE_APPLY(state_terms, ProblemTypes);

TEST_CASE("floor: fig4a holds n >= 0.2 re-simulated, KKT recomputed, price by re-solves") {
  const SolveResult free = solve(fig4a(0));
  REQUIRE(free.convergence == Convergence::converged);
  const ProblemSpec spec = fig4a(0.2);
  const SolveResult r = solve(spec);
  REQUIRE(r.constraints);
  const ConstraintReport& c = *r.constraints;
  CHECK(c.feasible);
  CHECK(c.n_held >= 0.2 - 1e-7);
  CHECK(r.J <= free.J + 1e-7);
  CHECK(c.price);
  CHECK(*c.price < 0);
  CHECK_FALSE(c.active_arcs.empty());

  // The returned control re-simulated: n >= n_min - 1e-6 on the grid.
  SimulationSpec sim;
  sim.model = ModelKind::opinion;
  sim.game = spec.game;
  sim.initial = spec.initial;
  sim.horizon = spec.horizon;
  sim.dt = spec.solver.dt;
  sim.control = FixedControl{.problem = ProblemKind::propaganda, .values = r.u};
  const SimulationResult s = simulate(sim);
  CHECK(*std::min_element(s.trajectory.n.begin(), s.trajectory.n.end()) >= 0.2 - 1e-6);

  // The KKT residual recomputed from the control and the multipliers alone.
  const long N = static_cast<long>(r.u.size());
  const double dt = spec.solver.dt, h = dt / 2;
  const PropagandaProblem p(spec);
  Passes<PropagandaProblem> passes(p, initial_state<PropagandaProblem>(spec), dt, N);
  const double J = passes.forward(r.u);
  CHECK(J == r.J);
  std::vector<PropagandaProblem::State> terms(2 * N + 1);
  double comp = 0, violation = 0, mass = 0;
  REQUIRE(static_cast<long>(c.multipliers.size()) == 2 * N + 1);
  for (long j = 0; j <= 2 * N; ++j) {
    const double mu = c.multipliers[j], gap = passes.half_grid()[j][1] - 0.2;
    CHECK(mu >= 0);
    terms[j] = {0, h * mu, 0};
    comp = std::max(comp, mu * std::abs(gap));
    violation = std::max(violation, -gap);
    mass += h * mu;
  }
  std::vector<double> g(N);
  exact_gradient(passes, r.u, g, nullptr, nullptr,
                 StateTerms<PropagandaProblem::State>{&terms, 1.0});
  double stationarity = 0;
  for (double gi : g) stationarity = std::max(stationarity, std::abs(gi) / dt);  // u is free
  // The reported residual is this one, and the verdict is converged exactly
  // when it is at most 1e-6.
  const double kkt = std::max({stationarity, comp, violation});
  CHECK(c.kkt_residual == doctest::Approx(kkt).epsilon(1e-9));
  CHECK((r.convergence == Convergence::converged) == (kkt <= 1e-6));
  CHECK(r.convergence == Convergence::converged);
  CHECK(violation <= 1e-7);
  CHECK(*c.price == doctest::Approx(-mass).epsilon(1e-12));

  // The price against central differences of re-solved constrained optima,
  // over a stencil where the floor binds at the same grid points (the
  // discrete J* has a kink wherever a touching point hops to the next one).
  const double d = 1e-4;
  const SolveResult up = solve(fig4a(0.2 + d)), down = solve(fig4a(0.2 - d));
  REQUIRE(up.constraints->feasible);
  REQUIRE(down.constraints->feasible);
  REQUIRE(up.convergence == Convergence::converged);
  REQUIRE(down.convergence == Convergence::converged);
  for (std::size_t j = 0; j < c.multipliers.size(); ++j) {
    REQUIRE((up.constraints->multipliers[j] > 0) == (c.multipliers[j] > 0));
    REQUIRE((down.constraints->multipliers[j] > 0) == (c.multipliers[j] > 0));
  }
  CHECK(up.J <= r.J + 1e-7);  // J non-increasing in n_min
  CHECK(r.J <= down.J + 1e-7);
  const double fd = (up.J - down.J) / (2 * d);
  CHECK(*c.price == doctest::Approx(fd).epsilon(1e-3).scale(0));
}

TEST_CASE("floor: a vanishing floor gives the unconstrained optimum") {
  const SolveResult free = solve(fig4a(0));
  const SolveResult r = solve(fig4a(1e-6));
  REQUIRE(r.constraints);
  CHECK(r.constraints->feasible);
  CHECK(r.J == doctest::Approx(free.J).epsilon(1e-9));
  CHECK(*r.constraints->price == 0);
}

TEST_CASE("floor: one no control holds is not a failure, max gives the highest floor") {
  // n(0) = 0.3: a floor of 0.5 fails at t = 0 whatever the control.
  const SolveResult r = solve(fig4a(0.5));
  REQUIRE(r.constraints);
  CHECK_FALSE(r.constraints->feasible);
  CHECK_FALSE(r.constraints->price);
  CHECK(r.constraints->max_violation >= 0.5 - 0.3 - 1e-12);
  ProblemSpec top = fig4a(0);
  top.constraints = Constraints{.n_min = 0, .n_min_max = true, .x_min = {}};
  const SolveResult m = solve(top);
  REQUIRE(m.constraints);
  CHECK(m.constraints->feasible);
  // The unholdable floor's control is the max-min one: it holds the same floor.
  CHECK(r.constraints->n_held == doctest::Approx(m.constraints->n_held).epsilon(1e-6));
  // Above the unconstrained optimum's lowest n, below n(0) = 0.3.
  const SolveResult free = solve(fig4a(0));
  CHECK(m.constraints->n_held >
        *std::min_element(free.trajectory.n.begin(), free.trajectory.n.end()));
  CHECK(m.constraints->n_held <= 0.3);
  // A floor just below the highest is held.
  const SolveResult below = solve(fig4a(m.constraints->n_held - 0.01));
  CHECK(below.constraints->feasible);
}

namespace {

// The lowest n on the state grid of the constant control c, by a forward pass.
template <class P>
double constant_lowest(const ProblemSpec& spec, long N, double c) {
  const P p(spec);
  Passes<P> passes(p, initial_state<P>(spec), spec.solver.dt, N);
  if (!std::isfinite(passes.forward(std::vector<double>(N, c))))
    return -std::numeric_limits<double>::infinity();
  double low = std::numeric_limits<double>::infinity();
  for (const auto& y : passes.half_grid()) low = std::min(low, P::plain(y, 1));
  return std::isfinite(low) ? low : -std::numeric_limits<double>::infinity();
}

double constant_lowest(const ProblemSpec& spec, long N, double c) {
  switch (spec.problem) {
    case ProblemKind::incentive: return constant_lowest<IncentiveProblem>(spec, N, c);
    case ProblemKind::propaganda: return constant_lowest<PropagandaProblem>(spec, N, c);
    case ProblemKind::awareness: return constant_lowest<AwarenessProblem>(spec, N, c);
  }
  return 0;
}

}  // namespace

TEST_CASE("floor: max holds at least what every constant control holds, each problem type") {
  // One preset per problem type (fig5b's stiff OTOC cycle among them, where
  // the rounds alone returned 0.0012 and constant awareness holds 0.094);
  // the list must cover every ProblemKind. The constants are the test's own
  // (denser than any the solver tries, and other points): none may hold a
  // higher floor than "max" returns.
  const std::vector<std::string> presets = {"fig2a", "fig4a", "fig5b"};
  std::vector<ProblemKind> covered;
  for (const std::string& name : presets) {
    CAPTURE(name);
    ProblemSpec s = test::preset_spec(name);
    s.solver.method = SolverMethod::lbfgsb;
    s.solver.dt = 0.05;
    s.after_horizon = 0;
    s.solver.iterations = 2000;
    covered.push_back(s.problem);
    const long N = std::lround(s.horizon / s.solver.dt);
    std::vector<double> constants;
    if (s.problem == ProblemKind::incentive) {
      for (int i = 0; i <= 40; ++i) constants.push_back(-s.u_max + s.u_max * i / 20.0);
    } else {
      constants.push_back(0);
      for (int k = -15; k <= 25; ++k) {
        const double m = std::pow(10.0, k / 8.0 + 0.01);
        constants.push_back(m);
        if (s.problem == ProblemKind::propaganda) constants.push_back(-m);
      }
    }
    double best = -std::numeric_limits<double>::infinity(), best_c = 0;
    for (double c : constants)
      if (const double m = constant_lowest(s, N, c); m > best) best = m, best_c = c;
    s.constraints = Constraints{.n_min = 0, .n_min_max = true, .x_min = {}};
    const SolveResult r = solve(s);
    REQUIRE(r.constraints);
    MESSAGE(name << ": max holds " << r.constraints->n_held << ", the best constant " << best_c
                 << " holds " << best);
    // To the contract's 1e-6: fig2a's "max" reaches n(0) = 0.3 by the rounds
    // (printed 0.3 beside the constant's 0.3), below it by less than 5e-7.
    CHECK(r.constraints->n_held >= best - 1e-6);
    CHECK(r.constraints->n_held <= s.initial.n);
  }
  for (ProblemKind k : kProblemKinds)
    CHECK(std::find(covered.begin(), covered.end(), k) != covered.end());
}

TEST_CASE("floor: a warm start from a neighbour's control and multipliers") {
  const SolveResult a = solve(fig4a(0.2));
  REQUIRE(a.convergence == Convergence::converged);
  ProblemSpec next = fig4a(0.205);
  const SolveResult cold = solve(next);
  REQUIRE(cold.convergence == Convergence::converged);
  next.solver.initial_guess = InitialGuess{};
  next.solver.initial_guess.kind = GuessKind::values;
  next.solver.initial_guess.values = a.u;
  const SolveResult u_only = solve(next);
  next.solver.initial_guess.multipliers = a.constraints->multipliers;
  next.solver.initial_guess.penalty = a.constraints->penalty;
  const SolveResult warm = solve(next);
  REQUIRE(warm.convergence == Convergence::converged);
  // The same optimum as the cold solve's, in fewer rounds than from the
  // control alone and than from cold.
  // Both converged to a KKT residual of 1e-6: J agrees to what that leaves
  // (price times the violation, measured 2.7e-9 relative).
  CHECK(warm.J == doctest::Approx(cold.J).epsilon(1e-8));
  CHECK(warm.constraints->n_held >= 0.205 - 1e-6);
  MESSAGE("gradient passes: cold "
          << cold.stats.gradient_passes << ", from u " << u_only.stats.gradient_passes
          << ", from u and mu " << warm.stats.gradient_passes << "; rounds "
          << cold.constraints->outer_iterations << ", " << u_only.constraints->outer_iterations
          << ", " << warm.constraints->outer_iterations);
  // Measured: 15 rounds cold, 15 from u alone, 5 from u, mu and the penalty.
  CHECK(2 * warm.constraints->outer_iterations < u_only.constraints->outer_iterations);
  CHECK(2 * warm.constraints->outer_iterations < cold.constraints->outer_iterations);
  CHECK(warm.stats.gradient_passes < cold.stats.gradient_passes);
}
