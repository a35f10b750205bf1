// J's rounding near the corners of the state box, in plain coordinates: the
// solver's check (solve.cpp) evaluates the same discretised J in extended
// precision where a state came within 1e-8 of 1, and says so when the two
// differ. The independent truth here is the logit-coordinate pass, a scheme of
// its own that holds 1 - x to full relative precision: at dt = 0.01 its J
// agrees with the plain scheme's exact value to far below the rounding seen.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "helpers.hpp"
#include "otoc/evaluate.hpp"

using namespace otoc;
using otoc::test::preset_spec;

namespace {

// The result's rounding warning, or "" if none.
std::string rounding_warning(const SolveResult& r) {
  for (const std::string& w : r.warnings)
    if (w.find("extended precision") != std::string::npos) return w;
  return "";
}

double J_in_logit_coordinates(ProblemSpec spec, const std::vector<double>& u) {
  spec.solver.coordinates = Coordinates::logit;
  ControlEvaluator ev(spec);
  return *ev.objective(u);
}

std::string fixed7(double v) {
  char s[32];
  std::snprintf(s, sizeof s, "%.7f", v);
  return s;
}

}  // namespace

TEST_CASE("fig5b: the plain J near x = 1 is rounding, and the result gives the extended value") {
  for (const SolverMethod method : {SolverMethod::hill_climb, SolverMethod::lbfgsb}) {
    CAPTURE(std::string(name(method)));
    ProblemSpec spec = preset_spec("fig5b");
    spec.solver.method = method;
    if (method == SolverMethod::lbfgsb) spec.solver.iterations = 3000;
    const SolveResult r = solve(spec);
    const double truth = J_in_logit_coordinates(spec, r.u);
    // fig5b passes within 4e-12 of x = 1: the double J is off in its fifth digit.
    CHECK(std::abs(r.J - truth) > 4e-5);
    const std::string warning = rounding_warning(r);
    REQUIRE(!warning.empty());
    const std::string head = "J is " + fixed7(r.J) + " in double but ";
    REQUIRE(warning.find(head) == 0);
    // The extended-precision J it reports is the logit scheme's to its 7 decimals.
    CHECK(std::stod(warning.substr(head.size())) == doctest::Approx(truth).epsilon(2e-8));
    CHECK(warning.find("x came within 3.9e-12 of 1") != std::string::npos);
  }
}

TEST_CASE("fig5b's optimum, evaluated without the rounding, lies below 10.24755") {
  // SPEC §7's converged fig5b value, 10.2475533, is the double pass's J: the
  // controls that reach it are worth about 10.24745. lbfgsb in plain
  // coordinates climbs that rounding and stalls in it, its double J inflated
  // above the same control's accurate value, and must not call that
  // converged. Solved in logit coordinates, where J has its digits, lbfgsb
  // converges to a KKT point of that scheme at 10.2474735; any plain-scheme
  // optimum is within that scheme's discretisation difference of it.
  ProblemSpec spec = preset_spec("fig5b");
  spec.solver.method = SolverMethod::lbfgsb;
  spec.solver.iterations = 3000;
  REQUIRE(spec.solver.coordinates == Coordinates::plain);  // the preset asks for the paper's scheme
  const SolveResult plain = solve(spec);
  const double plain_accurate = J_in_logit_coordinates(spec, plain.u);
  CHECK(plain.J - plain_accurate > 4e-5);
  CHECK(plain_accurate < 10.24745);
  CHECK((plain.convergence != Convergence::converged || plain.gradient_norm <= 1e-3));
  spec.solver.coordinates = Coordinates::logit;
  const SolveResult logit = solve(spec);
  CHECK(logit.status == SolveStatus::tolerance);
  CHECK(logit.gradient_norm < 1e-6);
  CHECK(logit.J == doctest::Approx(10.2474735).epsilon(1e-8));
  CHECK(logit.J < 10.24755 - 5e-5);
  CHECK(logit.J > plain_accurate);
  CHECK(rounding_warning(logit).empty());
}

TEST_CASE("away from the corners the plain J has its digits: no rounding warning") {
  for (const auto& preset : test::solve_preset_names()) {
    CAPTURE(preset);
    const SolveResult r = solve(preset_spec(preset));
    CHECK(rounding_warning(r).empty() == (preset != "fig5b"));
  }
}
