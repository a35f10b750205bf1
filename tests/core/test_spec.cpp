// Specs: the per-problem defaults, and the time grid resolved once by validation.
#include <doctest/doctest.h>

#include "otoc/evaluate.hpp"
#include "otoc/validate.hpp"

using namespace otoc;

TEST_CASE("default_spec holds the paper's settings of section 6") {
  for (ProblemKind kind : kProblemKinds) {
    CAPTURE(name(kind));
    const ProblemSpec s = default_spec(kind);
    const bool opinion = model_of(kind) == ModelKind::opinion;
    CHECK(s.problem == kind);
    CHECK(s.horizon == (opinion ? 50 : 100));
    CHECK(s.C1 == 1);
    CHECK(s.C2 == (opinion ? 1 : 0));
    CHECK(s.u_max == 1);
    CHECK(s.solver.dt == 0.01);
    CHECK(s.solver.iterations == 40);
    CHECK(s.after_horizon == 0);
    // Every default is valid: a spec needs only its game's A0 and initial state.
    CHECK(validate(s).empty());
  }
}

TEST_CASE("validation resolves the grid once: N, N_after and dt") {
  ProblemSpec p = default_spec(ProblemKind::propaganda);
  p.game.A0 = {4.5, 4, 3, 3};
  p.horizon = 50;
  p.after_horizon = 25;
  p.solver.dt = 0.02;
  const Grid g = validated_grid(p);
  CHECK(g.dt == 0.02);
  CHECK(g.intervals == 2500);
  CHECK(g.after_intervals == 1250);
  p.after_horizon = 0;
  CHECK(validated_grid(p).after_intervals == 0);
  p.horizon = 0.03;  // not a multiple of dt
  CHECK_THROWS_AS(validated_grid(p), InvalidSpec);

  SimulationSpec s;
  s.horizon = 3;
  s.dt = 0.1;
  const Grid sg = validated_grid(s);
  CHECK(sg.intervals == 30);
  CHECK(sg.dt == 0.1);
  CHECK(sg.after_intervals == 0);
  ControlEvaluator eval(default_spec(ProblemKind::incentive));
  CHECK(eval.intervals() == 10000);
  CHECK(eval.dt() == 0.01);
}

TEST_CASE("grid_intervals accepts decimal multiples and rejects the rest") {
  CHECK(grid_intervals(100, 0.01) == 10000);
  CHECK(grid_intervals(50, 0.01) == 5000);
  CHECK(grid_intervals(0.3, 0.1) == 3);
  CHECK(grid_intervals(1, 0.3) == -1);
  CHECK(grid_intervals(-1, 0.1) == -1);
  CHECK(grid_intervals(1, 0) == -1);
}
