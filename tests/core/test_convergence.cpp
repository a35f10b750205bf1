// The core's convergence verdict (judge_convergence, set by solve()): one
// rule per way a solve can stop, on preset runs whose behaviour is known.
#include <doctest/doctest.h>

#include <string>

#include "helpers.hpp"

using namespace otoc;
using otoc::test::preset_spec;

namespace {

ProblemSpec short_spec(const std::string& name, int iterations,
                       SolverMethod method = SolverMethod::hill_climb) {
  ProblemSpec spec = preset_spec(name);
  spec.solver.method = method;
  spec.solver.iterations = iterations;
  spec.after_horizon = 0;
  return spec;
}

bool starts_with(const std::string& text, const std::string& prefix) {
  return text.rfind(prefix, 0) == 0;
}

}  // namespace

TEST_CASE("convergence: hill_climb cut short at the iteration limit is not converged") {
  // fig4a at 10 iterations: |Theta| 0.249 against 13.8 at u_0, a 55-fold fall.
  const SolveResult r = solve(short_spec("fig4a", 10));
  REQUIRE(r.status == SolveStatus::iterations);
  CHECK(r.convergence == Convergence::not_converged);
  CAPTURE(r.convergence_reason);
  CHECK(starts_with(r.convergence_reason,
                    "Not converged: stopped by the iteration limit K at k = 10 with |Θ| = 0.249"));
  CHECK(r.convergence_reason.find("(13.8)") != std::string::npos);
}

TEST_CASE("convergence: hill_climb whose Theta fell 3500-fold by the limit is converged") {
  // fig4a's published 20 iterations (the dashboard's fig4a run).
  const SolveResult r = solve(short_spec("fig4a", 20));
  REQUIRE(r.status == SolveStatus::iterations);
  CHECK(r.convergence == Convergence::converged);
  CAPTURE(r.convergence_reason);
  CHECK(starts_with(r.convergence_reason, "Converged: stopped by the iteration limit K at k = 20"));
}

TEST_CASE("convergence: hill_climb stopped by theta_tolerance is converged") {
  ProblemSpec spec = short_spec("fig4a", 40);
  spec.solver.theta_tolerance = 0.1;
  const SolveResult r = solve(spec);
  REQUIRE(r.status == SolveStatus::tolerance);
  CHECK(r.convergence == Convergence::converged);
  CAPTURE(r.convergence_reason);
  CHECK(starts_with(r.convergence_reason, "Converged: |Θ| = "));
  CHECK(r.convergence_reason.find("solver.theta_tolerance = 0.1") != std::string::npos);
}

TEST_CASE("convergence: lbfgsb run to its own test is converged, cut short it is not") {
  // fig4a: tolerance at k = 21 with gradient_norm 1.6e-6.
  const SolveResult done = solve(short_spec("fig4a", 40, SolverMethod::lbfgsb));
  REQUIRE(done.status == SolveStatus::tolerance);
  CHECK(done.convergence == Convergence::converged);
  CHECK(starts_with(done.convergence_reason, "Converged: "));
  // At 10 iterations Theta has fallen 250000-fold but gradient_norm is 3.0e-3:
  // the gradient rule, not Theta's, says it is still climbing (J 8.633142 of 8.633196).
  const SolveResult cut = solve(short_spec("fig4a", 10, SolverMethod::lbfgsb));
  REQUIRE(cut.status == SolveStatus::iterations);
  CHECK(cut.gradient_norm > 1e-3);
  CHECK(cut.convergence == Convergence::not_converged);
  CAPTURE(cut.convergence_reason);
  CHECK(cut.convergence_reason.find("with gradient_norm = 0.00304, above 0.001") !=
        std::string::npos);
}

TEST_CASE("convergence: a cancelled solve is undetermined, whatever its Theta") {
  ProblemSpec spec = short_spec("fig4a", 40);
  int polls = 0;
  SolveHooks hooks;
  hooks.cancel_requested = [&] { return ++polls > 30; };
  const SolveResult r = solve(spec, hooks);
  REQUIRE(r.status == SolveStatus::cancelled);
  REQUIRE(r.has_solution());
  CHECK(r.convergence == Convergence::undetermined);
  CAPTURE(r.convergence_reason);
  CHECK(starts_with(r.convergence_reason, "Undetermined: cancelled at k = "));
}

TEST_CASE("convergence: a breakdown, or no iterate at all, is undetermined") {
  // The rule on results as solve() leaves them, without a solve that breaks.
  SolveResult r;
  r.status = SolveStatus::breakdown;
  CHECK(judge_convergence({}, r).verdict == Convergence::undetermined);  // no iterate
  r.history = {{0, 1.0, -5.0, 1.0, 0}, {1, 2.0, -4.0, std::nullopt, 0}};
  const ConvergenceVerdict v = judge_convergence({}, r);
  CHECK(v.verdict == Convergence::undetermined);
  CHECK(starts_with(v.reason, "Undetermined: a numerical breakdown stopped the solve at k = 1"));
  // The same history stopped by the limit: |Theta| 4 is not below 5/100.
  r.status = SolveStatus::iterations;
  CHECK(judge_convergence({}, r).verdict == Convergence::not_converged);
  r.history.back().theta = -0.049;  // a hundredth of 5 and a little less
  CHECK(judge_convergence({}, r).verdict == Convergence::converged);
  r.history.back().theta = -0.051;
  CHECK(judge_convergence({}, r).verdict == Convergence::not_converged);
  // A run that starts at its optimum: |Theta| below 1e-6 all along.
  r.history = {{0, 1.0, -1e-7, 1.0, 0}, {1, 1.0, -9e-7, std::nullopt, 0}};
  CHECK(judge_convergence({}, r).verdict == Convergence::converged);
}

TEST_CASE("convergence: names of the verdicts") {
  CHECK(std::string(name(Convergence::converged)) == "converged");
  CHECK(std::string(name(Convergence::not_converged)) == "not_converged");
  CHECK(std::string(name(Convergence::undetermined)) == "undetermined");
}
