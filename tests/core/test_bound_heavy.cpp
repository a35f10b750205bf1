// lbfgsb where the bounds bind: awareness (u >= 0) and incentive
// (|u| <= u_max, C2 > 0) problems in the V2 and OTOC regimes with half or
// more of the optimal control on a bound. The independent truth is
// tests/core/data/bound_heavy.json, written once by
// tests/core/reference/bound_heavy.py: SciPy's L-BFGS-B (m = 10, from
// u_0 = 0) on an adjoint of the same discretised J written in NumPy, with
// its optimum's J, its control and its evaluation count. A case whose
// trajectory comes within 1e-8 of a corner is solved there, and here, in
// logit coordinates, where J keeps its digits (README, "J's digits near the
// corners"); the others in plain coordinates.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <string>

#include "helpers.hpp"
#include "otoc/evaluate.hpp"
#include "problems.hpp"

using namespace otoc;
using nlohmann::json;

namespace {

const json& cases() {
  static const json data = [] {
    std::ifstream in(OTOC_BOUND_HEAVY_JSON);
    REQUIRE(in.good());
    return json::parse(in);
  }();
  return data.at("cases");
}

double relative(double a, double b) { return std::abs(a - b) / std::abs(b); }

// The share of u on a bound of the control set.
double on_bound(const ProblemSpec& spec, const std::vector<double>& u) {
  const detail::ControlBounds b = detail::control_bounds(spec.problem, spec.u_max);
  const auto n =
      std::count_if(u.begin(), u.end(), [&](double v) { return v <= b.lo || v >= b.hi; });
  return static_cast<double>(n) / static_cast<double>(u.size());
}

// The issue's visible case exactly as it was filed (coordinates auto).
ProblemSpec issue_case() {
  return codec::parse_problem(json::parse(R"({"problem": "awareness",
    "game": {"A0": [7, 4, 3, 3], "A1": [3, 1, 6, 2], "theta": 0.5, "gamma": 0.3},
    "initial": {"x": 0.6, "n": 0.45, "o": 0.92}, "horizon": 35,
    "objective": {"C1": 1, "C2": 0.01},
    "solver": {"iterations": 1000, "dt": 0.01, "method": "lbfgsb"}})"));
}

const json& issue_reference() {
  for (const json& c : cases())
    if (c.at("name") == "issue-awareness-otoc") return c;
  FAIL("no issue-awareness-otoc case");
  return cases().at(0);
}

}  // namespace

TEST_CASE("bound-heavy: the cases are what they claim, and otoc's J is the reference's J") {
  std::set<std::string> kinds;
  for (const json& c : cases()) {
    const std::string label = c.at("name");
    CAPTURE(label);
    const ProblemSpec spec = codec::parse_problem(c.at("spec"));
    CHECK(spec.solver.method == SolverMethod::lbfgsb);
    CHECK((spec.problem == ProblemKind::awareness || spec.problem == ProblemKind::incentive));
    CHECK(spec.C2 > 0);
    const std::string regime = spec.game.A0.R == 7 ? "OTOC" : "V2";
    CHECK((spec.game.A0.R == 7 || spec.game.A0.R == 4.5));
    kinds.insert(std::string(name(spec.problem)) + " " + regime);
    // Half to nine tenths of the reference's optimal control on a bound.
    const std::vector<double> u = c.at("u_ref");
    CHECK(c.at("on_bound").get<double>() == on_bound(spec, u));
    CHECK(on_bound(spec, u) >= 0.5);
    CHECK(on_bound(spec, u) <= 0.9);
    // The reference's optimum is a KKT point of the discretised problem.
    CHECK(c.at("gradient_norm_ref").get<double>() <= 1e-4);
    // The same discretised J: otoc's pass, in the case's coordinates, gives
    // the reference's control the reference's J (two implementations of
    // the same arithmetic, rounding apart).
    ControlEvaluator ev(spec);
    const auto J = ev.objective(u);
    REQUIRE(J);
    CHECK(relative(*J, c.at("J_ref").get<double>()) <= 1e-12);
    // Logit coordinates exactly where plain ones lose J's digits.
    CHECK((spec.solver.coordinates == Coordinates::logit) ==
          (c.at("corner_margin").get<double>() < 1e-8));
  }
  CHECK(cases().size() >= 6);
  CHECK(kinds ==
        std::set<std::string>{"awareness OTOC", "awareness V2", "incentive OTOC", "incentive V2"});
}

TEST_CASE("bound-heavy: lbfgsb from u_0 = 0 reaches the reference's optimum in its evaluations") {
  for (const json& c : cases()) {
    const std::string label = c.at("name");
    CAPTURE(label);
    ProblemSpec spec = codec::parse_problem(c.at("spec"));
    const double J_ref = c.at("J_ref");
    const long nfev = c.at("nfev");
    CAPTURE(nfev);
    // Run to its own tests: the optimum's J, converged, at a KKT point.
    const SolveResult r = solve(spec);
    CAPTURE(r.J);
    CAPTURE(r.stats.forward_passes);
    CAPTURE(r.convergence_reason);
    CHECK(relative(r.J, J_ref) <= 1e-7);
    CHECK(r.status == SolveStatus::tolerance);
    CHECK(r.convergence == Convergence::converged);
    CHECK(r.gradient_norm <= 1e-4);
    CHECK(on_bound(spec, r.u) >= 0.5);
    // Within 1.2 times the reference's evaluations (each a forward pass with
    // its adjoint, to the optimum's J to 1e-7 and past its own stopping
    // test): given that many forward passes, every trial of every search
    // counted, lbfgsb is there too.
    spec.solver.lbfgsb.max_evaluations = static_cast<int>(1.2 * static_cast<double>(nfev));
    const SolveResult cut = solve(spec);
    CAPTURE(cut.J);
    CHECK(cut.stats.forward_passes <= spec.solver.lbfgsb.max_evaluations);
    CHECK(relative(cut.J, J_ref) <= 1e-7);
  }
}

TEST_CASE("bound-heavy: the issue's visible case as filed converges, in logit coordinates") {
  // Coordinates auto: the plain attempt comes within 1e-8 of x = 1 at u_0
  // and is abandoned at once (two passes); the logit solve reaches the
  // reference optimum, which was computed in logit coordinates too.
  const json& ref = issue_reference();
  const SolveResult r = solve(issue_case());
  CAPTURE(r.convergence_reason);
  CHECK(r.coordinates == Coordinates::logit);
  CHECK(std::any_of(r.warnings.begin(), r.warnings.end(), [](const std::string& w) {
    return w.find(
               "solved in logit coordinates: in plain coordinates the trajectory came within "
               "1e-8 of a corner") == 0;
  }));
  CHECK(relative(r.J, ref.at("J_ref").get<double>()) <= 1e-7);
  CHECK(r.convergence == Convergence::converged);
  CHECK(r.gradient_norm <= 1e-4);
  // Abandoning the plain attempt cost two passes; the whole solve, both
  // attempts, stays within the reference's evaluations.
  CHECK(r.stats.forward_passes <= ref.at("nfev").get<long>());
}

TEST_CASE("bound-heavy: the issue's visible case in plain coordinates does not claim converged") {
  // 490144a: status tolerance, J 10.6511025, gradient_norm 6.2e-3, and the
  // verdict "converged". In plain coordinates x comes within 7e-12 of 1 and
  // J is rounding noise at 3e-5 (the result says so); the line search climbs
  // that noise until no step gains.
  ProblemSpec spec = issue_case();
  spec.solver.coordinates = Coordinates::plain;
  const SolveResult r = solve(spec);
  CAPTURE(r.convergence_reason);
  CHECK(r.coordinates == Coordinates::plain);
  CHECK(r.gradient_norm > 1e-3);
  CHECK(r.convergence == Convergence::not_converged);
  CHECK(r.status == SolveStatus::line_search_stalled);
  CHECK(r.convergence_reason.find("gradient_norm = ") != std::string::npos);
  CHECK(std::any_of(r.warnings.begin(), r.warnings.end(), [](const std::string& w) {
    return w.find("in extended precision") != std::string::npos;
  }));
  CHECK(r.J < issue_reference().at("J_ref").get<double>());
}
