// The JSON contract: every validation rule rejects with the right pointer,
// defaults per problem, and round trips.
#include <doctest/doctest.h>

#include "helpers.hpp"
#include "otoc/codec/sweep.hpp"
#include "otoc/summary.hpp"

using namespace otoc;
using nlohmann::json;

namespace {

// The pointers of every error parse_problem reports for `spec`.
std::vector<std::string> problem_errors(const json& spec) {
  try {
    codec::parse_problem(spec);
  } catch (const InvalidSpec& e) {
    std::vector<std::string> out;
    for (const auto& f : e.errors()) out.push_back(f.pointer);
    return out;
  }
  return {};
}

json base(const char* problem = "propaganda") {
  json j = {{"problem", problem},
            {"game", {{"A0", {4.5, 4, 3, 3}}}},
            {"initial", {{"x", 0.5}, {"n", 0.3}}}};
  if (std::string(problem) != "incentive") j["initial"]["o"] = 0.3;
  return j;
}

// Applies `path = value` to a copy of base(problem) via JSON pointer.
json with(const json& doc, const std::string& path, const json& value) {
  json j = doc;
  j[json::json_pointer(path)] = value;
  return j;
}

}  // namespace

TEST_CASE("a minimal spec gets the core's per-problem defaults") {
  // The core's default_spec is the one place the defaults live (its values
  // are the paper's, checked in tests/core/test_spec.cpp); the codec fills a
  // minimal spec from it, field for field.
  for (ProblemKind kind : kProblemKinds) {
    CAPTURE(name(kind));
    const json minimal = base(name(kind));
    ProblemSpec expected = default_spec(kind);
    expected.game.A0 = {4.5, 4, 3, 3};
    expected.initial.x = 0.5;
    expected.initial.n = 0.3;
    if (model_of(kind) == ModelKind::opinion) expected.initial.o = 0.3;
    CHECK(codec::to_json(codec::parse_problem(minimal)) == codec::to_json(expected));
  }
  const ProblemSpec prop = codec::parse_problem(base("propaganda"));
  CHECK(prop.C2 == 1);  // what a minimal opinion spec solves with
  CHECK(prop.game.A1.T == 6);
}

TEST_CASE("each validation rule rejects with the right pointer") {
  struct Case {
    const char* problem;
    const char* path;
    json value;
    const char* pointer;
  };
  const std::vector<Case> cases = {
      {"propaganda", "/initial/x", 0.0, "/initial/x"},
      {"propaganda", "/initial/n", 1.0, "/initial/n"},
      {"propaganda", "/initial/o", 1.5, "/initial/o"},
      {"propaganda", "/game/theta", 0.0, "/game/theta"},
      {"propaganda", "/game/gamma", -1.0, "/game/gamma"},
      {"propaganda", "/game/epsilon", 0.0, "/game/epsilon"},
      {"propaganda", "/game/A0", json::array({1, 2, 3}), "/game/A0"},
      {"propaganda", "/game/A0/2", "six", "/game/A0/2"},
      {"propaganda", "/objective/C1", 0.0, "/objective/C1"},
      {"propaganda", "/objective/C2", 0.0, "/objective/C2"},
      {"awareness", "/objective/C2", -1.0, "/objective/C2"},
      {"incentive", "/objective/C2", -0.1, "/objective/C2"},
      {"incentive", "/control/u_max", 0.0, "/control/u_max"},
      {"incentive", "/control/target", "Q0", "/control/target"},
      {"propaganda", "/control/u_max", 1.0, "/control/u_max"},
      {"propaganda", "/solver/alpha", 1.0, "/solver/alpha"},
      {"propaganda", "/solver/beta", 0.0, "/solver/beta"},
      {"propaganda", "/solver/dt", 0.0, "/solver/dt"},
      {"propaganda", "/solver/iterations", 100001, "/solver/iterations"},
      {"propaganda", "/solver/iterations", 2.5, "/solver/iterations"},
      {"propaganda", "/solver/theta_tolerance", -1, "/solver/theta_tolerance"},
      {"propaganda", "/horizon", 0, "/horizon"},
      {"propaganda", "/horizon", 10001, "/horizon"},  // 1,000,100 intervals at dt = 0.01
      {"propaganda", "/horizon", 0.015, "/horizon"},  // not a multiple of dt
      {"propaganda", "/after_horizon", -5, "/after_horizon"},
      {"propaganda",
       "/solver/initial_guess",
       {{"type", "values"}, {"values", {1, 2}}},
       "/solver/initial_guess/values"},
      {"propaganda",
       "/solver/initial_guess",
       {{"type", "sign_feedback"}},
       "/solver/initial_guess/type"},
      {"awareness",
       "/solver/initial_guess",
       {{"type", "constant"}, {"value", -1}},
       "/solver/initial_guess/value"},
      {"incentive",
       "/solver/initial_guess",
       {{"type", "constant"}, {"value", 2}},
       "/solver/initial_guess/value"},
      {"propaganda", "/solver/initial_guess", {{"type", "guess"}}, "/solver/initial_guess/type"},
      {"propaganda",
       "/solver/initial_guess",
       {{"type", "constant"}},
       "/solver/initial_guess/value"},
      {"propaganda", "/surprise", 1, "/surprise"},
      {"propaganda", "/game/delta", 1, "/game/delta"},
      {"incentive", "/initial/o", 0.3, "/initial/o"},
      {"propaganda", "/problem", "bribery", "/problem"},
      {"propaganda", "/game/theta", "0.5", "/game/theta"},
      {"propaganda", "/solver/coordinates", "polar", "/solver/coordinates"},
  };
  for (const auto& c : cases) {
    CAPTURE(c.path);
    CAPTURE(c.value.dump());
    const auto errors = problem_errors(with(base(c.problem), c.path, c.value));
    REQUIRE(errors.size() >= 1);
    CHECK(errors.front() == c.pointer);
  }
}

TEST_CASE("required fields, non-objects and every error at once") {
  CHECK(problem_errors(json::array()) == std::vector<std::string>{""});
  CHECK(problem_errors({{"game", {{"A0", {1, 2, 3, 4}}}}}) == std::vector<std::string>{"/problem"});
  json j = base();
  j.erase("initial");
  CHECK(problem_errors(j) == std::vector<std::string>{"/initial"});
  j = base();
  j["game"].erase("A0");
  CHECK(problem_errors(j) == std::vector<std::string>{"/game/A0"});
  j = with(with(base(), "/initial/x", 2), "/solver/dt", -1);
  CHECK(problem_errors(j).size() == 2);
}

TEST_CASE("values guesses must have exactly the grid length, in range") {
  json j = with(base("incentive"), "/horizon", 1);
  j["solver"] = {
      {"initial_guess", {{"type", "values"}, {"values", json(std::vector<double>(100, 0.5))}}}};
  CHECK(problem_errors(j).empty());
  j["solver"]["initial_guess"]["values"][17] = 1.5;
  CHECK(problem_errors(j) == std::vector<std::string>{"/solver/initial_guess/values/17"});
}

TEST_CASE("specs round-trip through to_json with every default filled in") {
  for (const auto& p : presets()) {
    CAPTURE(p.name);
    if (p.kind == "solve") {
      const json once = codec::to_json(codec::parse_problem(p.spec));
      CHECK(codec::to_json(codec::parse_problem(once)) == once);
    } else {
      const json once = codec::to_json(codec::parse_simulation(p.spec));
      CHECK(codec::to_json(codec::parse_simulation(once)) == once);
    }
  }
}

TEST_CASE("simulation specs: model and control must agree") {
  json s = find_preset("fig3-v2")->spec;
  s["horizon"] = 1;
  s["control"] = {{"problem", "incentive"}, {"values", json(std::vector<double>(100, 0.0))}};
  try {
    codec::parse_simulation(s);
    FAIL("expected InvalidSpec");
  } catch (const InvalidSpec& e) {
    CHECK(e.errors().front().pointer == "/control/problem");
  }
  s["control"]["problem"] = "propaganda";
  const SimulationResult r = simulate(codec::parse_simulation(s));
  CHECK(r.u.size() == 100);
  CHECK(r.trajectory.o.size() == 101);
}

TEST_CASE("result JSON holds the contract's fields and nothing non-finite") {
  ProblemSpec spec = test::preset_spec("fig2a");
  spec.solver.iterations = 2;
  const json j = codec::to_json(solve(spec));
  for (const char* key :
       {"J", "theta", "status", "history", "trajectory", "after", "switching_times", "stats"})
    CHECK(j.contains(key));
  CHECK(j["history"].size() == 3);
  CHECK(j["iterations_done"] == 2);
  CHECK(j["history"][2]["step"].is_null());
  CHECK(j["history"][2]["backtracks"].is_null());
  CHECK(j["history"][1]["backtracks"].is_number_integer());
  CHECK(j["trajectory"]["u"].size() == 10000);
  CHECK(j["trajectory"]["x"].size() == 10001);
  CHECK(!j["trajectory"].contains("o"));
  CHECK(j["trajectory"]["lambda"].contains("n"));
  // The last iterate's step and backtracks are the only nulls.
  const std::string text = j.dump();
  const auto first = text.find("null");
  CHECK(text.find("null", text.find("null", first + 1) + 1) == std::string::npos);
}

TEST_CASE("regime requests accept a game or a whole spec") {
  CHECK(classify(codec::parse_regime({{"game", {{"A0", {7, 4, 3, 3}}}}})).label == "OTOC");
  CHECK(classify(codec::parse_regime(find_preset("fig2a")->spec)).label == "V2");
  CHECK_THROWS_AS(codec::parse_regime({{"game", {{"A0", {7, 4, 3, 3}}, {"theta", -1}}}}),
                  InvalidSpec);
}

TEST_CASE("solver method, lbfgsb settings, starts and threads: bad values named by pointer") {
  struct Case {
    const char* problem;
    const char* path;
    json value;
    const char* pointer;
  };
  const json sign = {{"type", "sign_feedback"}};
  const std::vector<Case> cases = {
      {"propaganda", "/solver/method", "newton", "/solver/method"},
      {"propaganda", "/solver/method", 1, "/solver/method"},
      {"propaganda", "/solver/lbfgsb", 3, "/solver/lbfgsb"},
      {"propaganda", "/solver/lbfgsb/memory", 0, "/solver/lbfgsb/memory"},
      {"propaganda", "/solver/lbfgsb/memory", 2.5, "/solver/lbfgsb/memory"},
      {"propaganda", "/solver/lbfgsb/gradient_tolerance", -1e-9,
       "/solver/lbfgsb/gradient_tolerance"},
      {"propaganda", "/solver/lbfgsb/f_tolerance", "small", "/solver/lbfgsb/f_tolerance"},
      {"propaganda", "/solver/lbfgsb/max_evaluations", 0, "/solver/lbfgsb/max_evaluations"},
      {"propaganda", "/solver/lbfgsb/wolfe", 0.9, "/solver/lbfgsb/wolfe"},
      {"propaganda", "/solver/threads", -1, "/solver/threads"},
      {"propaganda", "/solver/threads", 1000, "/solver/threads"},
      {"propaganda", "/solver/starts", json::array(), "/solver/starts"},
      {"propaganda", "/solver/starts", {{"type", "zero"}}, "/solver/starts"},
      {"propaganda",
       "/solver/starts",
       {{{"type", "zero"}}, {{"type", "constant"}}},
       "/solver/starts/1/value"},
      {"propaganda", "/solver/starts", {{{"type", "zero"}}, 7}, "/solver/starts/1"},
      {"awareness",
       "/solver/starts",
       {{{"type", "constant"}, {"value", -1}}},
       "/solver/starts/0/value"},
      {"propaganda", "/solver/starts", {sign}, "/solver/starts/0/type"},
      {"incentive",
       "/solver/starts",
       {sign, {{"type", "sign_feedback"}, {"threshold", 1.5}}},
       "/solver/starts/1/threshold"},
      {"incentive",
       "/solver/initial_guess",
       {{"type", "sign_feedback"}, {"threshold", 0}},
       "/solver/initial_guess/threshold"},
      {"incentive",
       "/solver/initial_guess",
       {{"type", "zero"}, {"threshold", 0.5}},
       "/solver/initial_guess/threshold"},
      {"incentive",
       "/solver/initial_guess",
       {{"type", "sign_feedback"}, {"threshold", "half"}},
       "/solver/initial_guess/threshold"},
  };
  for (const auto& c : cases) {
    CAPTURE(c.path);
    CAPTURE(c.value.dump());
    const auto errors = problem_errors(with(base(c.problem), c.path, c.value));
    REQUIRE(errors.size() >= 1);
    CHECK(errors.front() == c.pointer);
    CHECK(errors.size() == 1);
  }
  // initial_guess and starts exclude each other.
  json both = with(base("incentive"), "/solver/starts", {{{"type", "zero"}}});
  both["solver"]["initial_guess"] = {{"type", "zero"}};
  CHECK(problem_errors(both) == std::vector<std::string>{"/solver/starts"});
}

TEST_CASE("the new solver fields parse, default and round-trip") {
  const ProblemSpec d = codec::parse_problem(base());
  CHECK(d.solver.method == SolverMethod::hill_climb);
  CHECK(d.solver.starts.empty());
  CHECK(d.solver.threads == 0);
  CHECK(d.solver.lbfgsb.memory == 10);
  json j = with(base("incentive"), "/solver/method", "lbfgsb");
  j["solver"]["lbfgsb"] = {{"memory", 5}, {"max_evaluations", 77}};
  j["solver"]["starts"] = {{{"type", "sign_feedback"}, {"threshold", 0.55}},
                           {{"type", "sign_feedback"}},
                           {{"type", "constant"}, {"value", 0.5}}};
  j["solver"]["threads"] = 2;
  const ProblemSpec s = codec::parse_problem(j);
  CHECK(s.solver.method == SolverMethod::lbfgsb);
  CHECK(s.solver.lbfgsb.memory == 5);
  CHECK(s.solver.lbfgsb.max_evaluations == 77);
  CHECK(s.solver.lbfgsb.gradient_tolerance == LbfgsbOptions{}.gradient_tolerance);
  REQUIRE(s.solver.starts.size() == 3);
  CHECK(s.solver.starts[0].threshold == 0.55);
  CHECK(!s.solver.starts[1].threshold);
  CHECK(s.solver.starts[2].value == 0.5);
  CHECK(s.solver.threads == 2);
  const json once = codec::to_json(s);
  CHECK(!once["solver"].contains("initial_guess"));
  CHECK(once["solver"]["starts"][0]["threshold"] == 0.55);
  CHECK(codec::to_json(codec::parse_problem(once)) == once);
}

TEST_CASE("result JSON: gradient_norm, gradient passes and, for multi-start, every start") {
  ProblemSpec spec = test::preset_spec("fig4a");
  spec.horizon = 5;
  spec.after_horizon = 0;
  spec.solver.iterations = 2;
  const json single = codec::to_json(solve(spec));
  CHECK(single["gradient_norm"].is_number());
  CHECK(single["gradient_norm"].get<double>() > 0);
  CHECK(single["stats"]["gradient_passes"] == 1);
  CHECK(!single.contains("starts"));
  spec.solver.starts = {InitialGuess{},
                        InitialGuess{GuessKind::constant, 0.5, {}, std::nullopt, {}, std::nullopt}};
  const json multi = codec::to_json(solve(spec));
  REQUIRE(multi["starts"].size() == 2);
  for (const auto& s : multi["starts"])
    for (const char* key : {"guess", "J", "theta", "gradient_norm", "status", "iterations"})
      CHECK(s.contains(key));
  CHECK(multi["starts"][1]["guess"]["value"] == 0.5);
  CHECK(multi["starts"][0]["iterations"] == 2);
  CHECK(multi["stats"]["gradient_passes"] == 2);
}

TEST_CASE("an iterate and the stats read back as they were written, and a malformed one throws") {
  ProblemSpec spec = test::preset_spec("fig4a");
  spec.horizon = 5;
  spec.after_horizon = 0;
  spec.solver.iterations = 3;
  const SolveResult r = solve(spec);
  REQUIRE(r.history.size() == 4);
  for (const IterationRecord& rec : r.history) {
    const IterationRecord back = codec::parse_iteration(codec::to_json(rec));
    CHECK(back.k == rec.k);
    CHECK(back.J == rec.J);  // exactly: the serialiser prints round-trip digits
    CHECK(back.theta == rec.theta);
    CHECK(back.step == rec.step);
    CHECK(back.backtracks == rec.backtracks);
  }
  CHECK(!r.history.back().step);  // the last iterate took no step: null step and backtracks
  const SolveStats s = codec::parse_stats(codec::to_json(r.stats));
  CHECK(s.forward_passes == r.stats.forward_passes);
  CHECK(s.backward_passes == r.stats.backward_passes);
  CHECK(s.gradient_passes == r.stats.gradient_passes);
  CHECK(s.solve_ms == r.stats.solve_ms);
  json bad = codec::to_json(r.history[0]);
  bad.erase("theta");
  CHECK_THROWS(codec::parse_iteration(bad));
  bad = codec::to_json(r.stats);
  bad["forward_passes"] = "many";
  CHECK_THROWS(codec::parse_stats(bad));
}

TEST_CASE("result JSON: the core's convergence verdict and its reason, as the core set them") {
  ProblemSpec spec = test::preset_spec("fig4a");
  spec.after_horizon = 0;
  spec.solver.iterations = 10;  // cut short: not converged
  const SolveResult r = solve(spec);
  REQUIRE(r.convergence == Convergence::not_converged);
  const json j = codec::to_json(r);
  CHECK(j["convergence"] == "not_converged");
  CHECK(j["convergence_reason"] == r.convergence_reason);
  // Through text and back: the reason's UTF-8 (|Θ|, u₀) survives exactly.
  const json back = json::parse(j.dump());
  CHECK(back["convergence_reason"].get<std::string>() == r.convergence_reason);
  // The summary (a sweep row, a job's summary) carries the verdict by the same name.
  const json s = codec::to_json(summarise(spec, r));
  CHECK(s["convergence"] == "not_converged");
  CHECK(s["solver_status"] == "iterations");
}

TEST_CASE("summary: n_mean is the trapezoid rule's mean of n over [0, T_f]") {
  const ProblemSpec spec = test::preset_spec("fig4a");
  // n = t^2 on [0, 1] in N steps: the trapezoid rule gives 1/3 + 1/(6 N^2) exactly.
  const int N = 8;
  SolveResult r;
  r.u.assign(N, 0.0);
  for (int i = 0; i <= N; ++i) {
    const double t = static_cast<double>(i) / N;
    r.trajectory.n.push_back(t * t);
    r.trajectory.x.push_back(0.5);
  }
  const SolveSummary s = summarise(spec, r);
  CHECK(s.n_mean == doctest::Approx(1.0 / 3 + 1.0 / (6.0 * N * N)).epsilon(1e-15));
  CHECK(codec::to_json(s)["n_mean"].get<double>() == s.n_mean);
  // A solved trajectory's mean lies between its lowest and highest n.
  ProblemSpec short_spec = spec;
  short_spec.solver.iterations = 2;
  const SolveResult solved = solve(short_spec);
  const SolveSummary t = summarise(short_spec, solved);
  const auto [lo, hi] = std::minmax_element(solved.trajectory.n.begin(), solved.trajectory.n.end());
  CHECK(t.n_mean > *lo);
  CHECK(t.n_mean < *hi);
}
