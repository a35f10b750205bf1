// The floor's contract on the paper's problems (SPEC §8): fig2a's, fig4a's,
// fig5a's and fig5b's problems under floors of 0.1, 0.2, 0.3, 0.5 and "max",
// each result checked against what the test recomputes itself: the control
// re-simulated by simulate(), the KKT residual from the control and the
// multipliers by the exact gradient, J against the unconstrained optimum and
// along the floors, a vanishing floor against the unconstrained optimum, and
// the price against central differences of re-solved optima. CTest runs a
// reduced grid (dt = 0.05, the cells that solve in seconds); OTOC_FLOOR_GRID
// = full runs every cell.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "exact_gradient.hpp"
#include "helpers.hpp"
#include "hill_climb.hpp"
#include "otoc/solver.hpp"
#include "passes.hpp"
#include "problem_types.hpp"

using namespace otoc;
using namespace otoc::detail;

namespace {

constexpr double kFree = -1;  // no floor
constexpr double kMax = -2;   // "n_min": "max"

ProblemSpec grid_spec(const std::string& preset, double n_min) {
  ProblemSpec s = test::preset_spec(preset);
  s.solver.method = SolverMethod::lbfgsb;
  s.solver.dt = 0.05;
  s.after_horizon = 0;
  s.solver.iterations = 2000;
  if (n_min == kMax)
    s.constraints = Constraints{.n_min = 0, .n_min_max = true, .x_min = {}};
  else if (n_min != kFree)
    s.constraints = Constraints{.n_min = n_min, .n_min_max = false, .x_min = {}};
  return s;
}

// The lowest n of `u` re-simulated on the state grid by simulate().
double resimulated_lowest(const ProblemSpec& spec, const std::vector<double>& u) {
  SimulationSpec sim;
  sim.model = model_of(spec.problem);
  sim.game = spec.game;
  sim.initial = spec.initial;
  sim.horizon = spec.horizon;
  sim.dt = spec.solver.dt;
  sim.control = FixedControl{.problem = spec.problem, .target = spec.target, .values = u};
  const SimulationResult s = simulate(sim);
  return *std::min_element(s.trajectory.n.begin(), s.trajectory.n.end());
}

// The KKT residual of (u, mu) recomputed here: the Lagrangian J + sum_j h mu_j
// (n_j - n_min)'s gradient by the exact gradient, projected on the control
// set per unit time; complementarity; violation. In the coordinates the
// result was solved in.
template <class P>
double kkt_in(const ProblemSpec& spec, const SolveResult& r) {
  const ConstraintReport& c = *r.constraints;
  const long N = static_cast<long>(r.u.size());
  const double dt = spec.solver.dt, h = dt / 2;
  const P p(spec);
  Passes<P> passes(p, initial_state<P>(spec), dt, N);
  passes.forward(r.u);
  std::vector<typename P::State> terms(2 * N + 1);
  double comp = 0, violation = 0;
  for (long j = 0; j <= 2 * N; ++j) {
    const double mu = c.multipliers[j];
    const double gap = static_cast<double>(P::plain(passes.half_grid()[j], 1)) - c.n_min;
    CHECK(mu >= 0);
    terms[j] = (h * mu) * P::plain_gradient(passes.half_grid()[j], 1);
    comp = std::max(comp, mu * std::abs(gap));
    violation = std::max(violation, -gap);
  }
  std::vector<double> g(N);
  exact_gradient(passes, r.u, g, nullptr, nullptr, StateTerms<typename P::State>{&terms, 1.0});
  const double lo = spec.problem == ProblemKind::incentive ? -spec.u_max
                    : spec.problem == ProblemKind::awareness
                        ? 0.0
                        : -std::numeric_limits<double>::infinity();
  const double hi =
      spec.problem == ProblemKind::propaganda || spec.problem == ProblemKind::awareness
          ? std::numeric_limits<double>::infinity()
          : spec.u_max;
  double stationarity = 0;
  for (long i = 0; i < N; ++i) {
    const bool held = (r.u[i] <= lo && g[i] < 0) || (r.u[i] >= hi && g[i] > 0);
    if (!held) stationarity = std::max(stationarity, std::abs(g[i]) / dt);
  }
  return std::max({stationarity, comp, violation});
}

double recomputed_kkt(const ProblemSpec& spec, const SolveResult& r) {
  const bool logit = r.coordinates == Coordinates::logit;
  switch (spec.problem) {
    case ProblemKind::incentive:
      return logit ? kkt_in<IncentiveLogit>(spec, r) : kkt_in<IncentiveProblem>(spec, r);
    case ProblemKind::propaganda:
      return logit ? kkt_in<PropagandaLogit>(spec, r) : kkt_in<PropagandaProblem>(spec, r);
    case ProblemKind::awareness:
      return logit ? kkt_in<AwarenessLogit>(spec, r) : kkt_in<AwarenessProblem>(spec, r);
  }
  return 0;
}

struct Cell {
  std::string preset;
  std::vector<double> floors;  // ascending, then kMax if asked
  // Every floor it holds ends converged (fig2a's bang-bang incentive at 0.2
  // and 0.3 does not yet: its inner solves reach their iteration budget).
  bool converges = false;
};

// Returns how many prices were checked against central differences.
int check_grid(const std::vector<Cell>& cells) {
  int priced = 0;
  for (const Cell& cell : cells) {
    CAPTURE(cell.preset);
    const SolveResult free = solve(grid_spec(cell.preset, kFree));
    REQUIRE(free.convergence == Convergence::converged);
    // A vanishing floor: the unconstrained optimum to 1e-9 relative.
    const SolveResult tiny = solve(grid_spec(cell.preset, 1e-6));
    REQUIRE(tiny.constraints);
    CHECK(tiny.constraints->feasible);
    CHECK(tiny.J == doctest::Approx(free.J).epsilon(1e-9));
    double last_J = free.J, highest_held = 0;
    for (double a : cell.floors) {
      CAPTURE(a);
      const ProblemSpec spec = grid_spec(cell.preset, a);
      const SolveResult r = solve(spec);
      REQUIRE(r.has_solution());
      REQUIRE(r.constraints);
      const ConstraintReport& c = *r.constraints;
      const double lowest = resimulated_lowest(spec, r.u);
      // n_held is the lowest n on the state grid, the RK4 half-grid;
      // simulate() reports the points t_i = i dt of that same integration,
      // none lower, to the contract's 1e-6: a result solved in logit
      // coordinates is re-simulated in plain ones (measured 2.4e-8 apart).
      CHECK(lowest >= c.n_held - 1e-6);
      CHECK(lowest - c.n_held <= 1e-3);
      highest_held = std::max(highest_held, c.n_held);
      if (a == kMax) {
        // The highest floor: at least every floor a control was found to hold.
        CHECK(c.n_held >= highest_held - 1e-9);
        CHECK(c.n_held <= spec.initial.n);
        continue;
      }
      if (c.feasible) {
        CHECK(lowest >= a - 1e-6);
        CHECK(c.n_held >= a - 1e-6);
        CHECK(r.J <= free.J + 1e-7);
        CHECK(r.J <= last_J + 1e-7);  // J non-increasing in n_min
        last_J = r.J;
        REQUIRE(c.price);
        if (cell.converges) CHECK(r.convergence == Convergence::converged);
      } else {
        CHECK(lowest < a - 1e-6);
        CHECK_FALSE(c.price);
        CHECK(c.max_violation == doctest::Approx(a - c.n_held).epsilon(1e-12));
      }
      // The residual as the test recomputes it, and the verdict by its rule.
      REQUIRE(static_cast<long>(c.multipliers.size()) == 2 * static_cast<long>(r.u.size()) + 1);
      const double kkt = recomputed_kkt(spec, r);
      CHECK(c.kkt_residual == doctest::Approx(kkt).epsilon(1e-6).scale(1e-12));
      CHECK((r.convergence == Convergence::converged) == (c.feasible && kkt <= 1e-6));
      // The price against central differences of re-solved optima, where
      // the optimum converged. The discrete J*(n_min) is smooth only while
      // the grid points where the floor binds stay the same: a touching
      // point hops from one grid point to the next as the floor rises, a
      // kink every few thousandths of n_min (fig4a at 0.1). So the central
      // difference spans d = 1e-4 and is compared where the three solves
      // bind at the same points; across a kink the price must lie between
      // the one-sided quotients over 0.005 instead.
      if (r.convergence == Convergence::converged) {
        auto support = [](const SolveResult& s) {
          std::vector<std::size_t> on;
          for (std::size_t j = 0; j < s.constraints->multipliers.size(); ++j)
            if (s.constraints->multipliers[j] > 0) on.push_back(j);
          return on;
        };
        const double d = 1e-4;
        const SolveResult up = solve(grid_spec(cell.preset, a + d));
        const SolveResult down = solve(grid_spec(cell.preset, a - d));
        if (up.convergence == Convergence::converged &&
            down.convergence == Convergence::converged) {
          if (support(up) == support(r) && support(down) == support(r)) {
            const double fd = (up.J - down.J) / (2 * d);
            CHECK(*c.price == doctest::Approx(fd).epsilon(1e-3).scale(0));
            ++priced;
          } else {
            const double D = 0.005;
            const SolveResult up2 = solve(grid_spec(cell.preset, a + D));
            const SolveResult down2 = solve(grid_spec(cell.preset, a - D));
            const double left = (r.J - down2.J) / D, right = (up2.J - r.J) / D;
            MESSAGE(cell.preset << " " << a << ": a kink within 1e-4; price " << *c.price
                                << " against one-sided " << left << ", " << right);
            CHECK(*c.price <= std::max(left, right) + 1e-3 * std::abs(*c.price));
            CHECK(*c.price >= std::min(left, right) - 1e-3 * std::abs(*c.price));
          }
        }
      }
    }
  }
  return priced;
}

}  // namespace

TEST_CASE("floor grid: the paper's problems under floors, each claim recomputed") {
  const char* env = std::getenv("OTOC_FLOOR_GRID");
  if (env && std::string(env) == "full") {
    const std::vector<double> floors = {0.1, 0.2, 0.3, 0.5, kMax};
    const int priced = check_grid({{"fig2a", floors, false},
                                   {"fig4a", floors, true},
                                   {"fig5a", floors, true},
                                   {"fig5b", floors, false}});
    MESSAGE(priced << " prices checked against central differences");
  } else {
    CHECK(check_grid({{"fig4a", {0.1, 0.2, 0.5, kMax}, true}, {"fig5a", {0.2}, true}}) >= 1);
  }
}
