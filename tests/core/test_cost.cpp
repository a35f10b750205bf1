// The cost model against what solves really take: each solve runs in a child
// process and its peak resident memory (getrusage of that child, less the
// parent's resident set at the fork it inherits) is compared with
// estimate_cost(). Also: a multi-start keeps one result whole, and a thread
// the system refuses leaves the solve as it would be on fewer threads.
#include <doctest/doctest.h>

#include <unistd.h>

#include <cstdlib>
#include <string>

#include "child_memory.hpp"
#include "helpers.hpp"
#include "otoc/cost.hpp"

using namespace otoc;

namespace {

using test::ChildRun;
using test::in_child;

ProblemSpec large(ProblemKind kind, SolverMethod method) {
  ProblemSpec s = default_spec(kind);
  s.game.A0 = kind == ProblemKind::incentive ? Payoffs{3, 1, 6, 2} : Payoffs{4.5, 4, 3, 3};
  s.horizon = 20;
  s.solver.dt = 1e-4;  // 2 x 10^5 intervals: buffers well above the process's own pages
  s.solver.iterations = 1;
  s.solver.method = method;
  s.solver.coordinates = Coordinates::plain;
  if (kind != ProblemKind::incentive) s.after_horizon = 10;
  return s;
}

}  // namespace

TEST_CASE("estimate_cost bounds a solve's peak memory, within a factor of 2.5") {
  for (ProblemKind kind : {ProblemKind::incentive, ProblemKind::propaganda}) {
    for (SolverMethod method : {SolverMethod::hill_climb, SolverMethod::lbfgsb}) {
      const ProblemSpec spec = large(kind, method);
      const std::string what = std::string(name(kind)) + " " + name(method);
      CAPTURE(what);
      const SolveCost cost = estimate_cost(spec);
      const ChildRun run = in_child([&] { return solve(spec).has_solution() ? 0 : 1; });
      REQUIRE(run.exit_code == 0);
      MESSAGE("estimate " << cost.peak_bytes / 1e6 << " MB, measured " << run.peak_bytes / 1e6
                          << " MB");
      CHECK(run.peak_bytes <= cost.peak_bytes);
      // An upper bound: buffers a run may allocate (an extrapolating line
      // search's spares, an interruptible pass's copy) count though this
      // short run may not touch them.
      CHECK(cost.peak_bytes <= 2.5 * run.peak_bytes);
      CHECK(cost.work == doctest::Approx(2e5 * 2));
    }
  }
}

TEST_CASE("estimate_cost: work and memory grow with starts and threads as solve() runs them") {
  ProblemSpec spec = large(ProblemKind::incentive, SolverMethod::hill_climb);
  spec.solver.starts.assign(8, InitialGuess{});
  spec.solver.threads = 256;
  const SolveCost one = estimate_cost(large(ProblemKind::incentive, SolverMethod::hill_climb));
  const SolveCost many = estimate_cost(spec);
  CHECK(many.work == doctest::Approx(8 * one.work));
  CHECK(many.threads == 8);  // at most one thread per start
  CHECK(estimate_cost(spec, 2).threads == 2);
  CHECK(solve_threads(spec.solver, 2) == 2);
  CHECK(estimate_cost(spec, 2).peak_bytes < many.peak_bytes / 3);
  spec.solver.lbfgsb.memory = 100;
  spec.solver.method = SolverMethod::lbfgsb;
  // L-BFGS-B's memory holds 2 x memory vectors of N.
  CHECK(estimate_cost(spec, 1).peak_bytes > 2 * 100 * 2e5 * 8);
}

TEST_CASE("a multi-start keeps the best start's result whole, the others' outcomes only") {
  ProblemSpec spec = large(ProblemKind::incentive, SolverMethod::hill_climb);
  spec.solver.iterations = 0;
  for (int i = 0; i < 12; ++i) {
    InitialGuess g;
    g.kind = GuessKind::constant;
    g.value = -0.9 + 0.15 * i;
    spec.solver.starts.push_back(g);
  }
  spec.solver.threads = 1;
  const SolveCost cost = estimate_cost(spec);
  const ChildRun run = in_child([&] {
    const SolveResult r = solve(spec);
    return r.has_solution() && r.starts.size() == 12 ? 0 : 1;
  });
  REQUIRE(run.exit_code == 0);
  MESSAGE("estimate " << cost.peak_bytes / 1e6 << " MB, measured " << run.peak_bytes / 1e6
                      << " MB");
  CHECK(run.peak_bytes <= cost.peak_bytes);
}

TEST_CASE("a thread the system refuses: the starts run on fewer, with the same outcome") {
  ProblemSpec spec = test::preset_spec("fig2a");
  spec.solver.iterations = 5;
  for (double v : {-1.0, -0.5, 0.0, 0.5, 1.0}) {
    InitialGuess g;
    g.kind = GuessKind::constant;
    g.value = v;
    spec.solver.starts.push_back(g);
  }
  spec.solver.threads = 5;
  const SolveResult reference = solve(spec);
  REQUIRE(reference.has_solution());
  const ChildRun run = in_child([&] {
    // RLIMIT_NPROC counts the threads of the real user; root is exempt, so
    // the child becomes nobody, who runs nothing else here.
    if (getuid() == 0 && setuid(65534) != 0) return 10;
    // The child and two threads: the third of the four extra the starts
    // ask for is refused while two already run.
    const rlimit three{3, 3};
    if (setrlimit(RLIMIT_NPROC, &three) != 0) return 11;
    const SolveResult r = solve(spec);
    bool refused = false;
    for (const auto& w : r.warnings) refused = refused || w.find("refused") != std::string::npos;
    if (!refused) return 2;
    if (r.J != reference.J || r.u != reference.u || r.starts.size() != 5) return 3;
    for (std::size_t i = 0; i < 5; ++i)
      if (r.starts[i].J != reference.starts[i].J) return 4;
    return 0;
  });
  CHECK(run.exit_code == 0);  // -1: killed by a signal (std::terminate's abort); 5: threw
}
