// The core's convergence verdict (judge_convergence, set by solve()): one
// rule per way a solve can stop, on preset runs whose behaviour is known.
#include <doctest/doctest.h>

#include <cmath>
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

// An lbfgsb result whose last iteration, k, raised J by `gain` to J, with
// Theta `theta` there and its first iterate far below.
SolveResult flat_result(SolveStatus status, int k, double J, double gain, double theta,
                        double gradient_norm) {
  SolveResult r;
  r.status = status;
  r.history = {{0, J - 1.3, -40.0, 1.0, 0},
               {k - 1, J - gain, theta, 1.0, 0},
               {k, J, theta, std::nullopt, 0}};
  r.gradient_norm = gradient_norm;
  return r;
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

TEST_CASE("convergence: lbfgsb is converged only when the gradient agrees, whichever test passed") {
  // The visible awareness case as 490144a returned it: status
  // tolerance (the last iteration raised J by less than f_tolerance times
  // max(1, |J|)) at gradient_norm 6.2e-3, J 8.8e-5 below its optimum. A
  // stored result like it is judged again on read, by this rule.
  SolverOptions lbfgsb;
  lbfgsb.method = SolverMethod::lbfgsb;
  SolveResult r = flat_result(SolveStatus::tolerance, 102, 10.651102545893357, 4e-13, -1e-9,
                              0.006245906720627201);
  ConvergenceVerdict v = judge_convergence(lbfgsb, r);
  CHECK(v.verdict == Convergence::not_converged);
  CAPTURE(v.reason);
  // Both figures: the gain that passed f_tolerance, the gradient that did not agree.
  CHECK(starts_with(v.reason,
                    "Not converged: the last iteration raised J by 3.75e-14 times "
                    "max(1, |J|), within solver.lbfgsb.f_tolerance = 1e-13 at k = 102, "
                    "but gradient_norm = 0.00625 is above 0.001"));
  // The same stop with the gradient settled is converged, naming the test.
  r.gradient_norm = 2.3e-5;
  v = judge_convergence(lbfgsb, r);
  CHECK(v.verdict == Convergence::converged);
  CHECK(starts_with(v.reason, "Converged: the last iteration raised J by 3.75e-14"));
  CHECK(v.reason.find("gradient_norm = 2.3e-05") != std::string::npos);
  // At the line: 1e-3 is settled, the next double above it is not.
  r.gradient_norm = kLbfgsbSettledGradient;
  CHECK(judge_convergence(lbfgsb, r).verdict == Convergence::converged);
  r.gradient_norm = std::nextafter(kLbfgsbSettledGradient, 1.0);
  CHECK(judge_convergence(lbfgsb, r).verdict == Convergence::not_converged);
  // A gradient_tolerance set above the line does not make its stop converged.
  lbfgsb.lbfgsb.gradient_tolerance = 1e-2;
  r.gradient_norm = 5e-3;
  v = judge_convergence(lbfgsb, r);
  CHECK(v.verdict == Convergence::not_converged);
  CHECK(starts_with(v.reason,
                    "Not converged: gradient_norm reached "
                    "solver.lbfgsb.gradient_tolerance = 0.01 at k = 102, but "
                    "gradient_norm = 0.005 is above 0.001"));
  // Nor does theta_tolerance.
  lbfgsb.lbfgsb.gradient_tolerance = 1e-8;
  lbfgsb.theta_tolerance = 1e-6;
  v = judge_convergence(lbfgsb, r);
  CHECK(v.verdict == Convergence::not_converged);
  CHECK(starts_with(v.reason, "Not converged: |Θ| = 1e-09 reached solver.theta_tolerance"));
  // hill_climb is held to Theta, not to the gradient (README: fig2b at Theta = 0).
  SolverOptions hill;
  hill.theta_tolerance = 1e-6;
  CHECK(judge_convergence(hill, r).verdict == Convergence::converged);
}

TEST_CASE("convergence: a stall after J flattened names the gain and the gradient") {
  SolverOptions lbfgsb;
  lbfgsb.method = SolverMethod::lbfgsb;
  const SolveResult r =
      flat_result(SolveStatus::line_search_stalled, 59, 10.65082911, 1e-13, -1e-6, 0.024);
  const ConvergenceVerdict v = judge_convergence(lbfgsb, r);
  CHECK(v.verdict == Convergence::not_converged);
  CAPTURE(v.reason);
  CHECK(starts_with(v.reason,
                    "Not converged: stopped by a stalled line search at k = 59 with "
                    "gradient_norm = 0.024, above 0.001"));
  CHECK(v.reason.find("J had flattened (the last iteration raised it by 9.34e-15 times "
                      "max(1, |J|), within solver.lbfgsb.f_tolerance = 1e-13)") !=
        std::string::npos);
  CHECK(v.reason.find("try solver.coordinates \"logit\"") != std::string::npos);
}

TEST_CASE("convergence: no lbfgsb preset result is converged above gradient_norm 1e-3") {
  // Every preset, cut short and run on, in its own coordinates.
  for (const auto& name : test::solve_preset_names()) {
    for (int iterations : {10, 40, 400}) {
      CAPTURE(name);
      CAPTURE(iterations);
      const SolveResult r = solve(short_spec(name, iterations, SolverMethod::lbfgsb));
      CAPTURE(r.convergence_reason);
      if (r.convergence == Convergence::converged) CHECK(r.gradient_norm <= 1e-3);
      if (r.status == SolveStatus::tolerance && r.gradient_norm > 1e-3)
        CHECK(r.convergence == Convergence::not_converged);
    }
  }
}
