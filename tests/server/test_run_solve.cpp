// run_solve, a job's solve as a pure function: every way a job can end,
// without threads, a store or a server.
#include <doctest/doctest.h>

#include <set>

#include "otoc/codec/codec.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/solver.hpp"
#include "run_solve.hpp"
#include "stored_result.hpp"

using namespace otoc;
using namespace otoc::server;
using nlohmann::json;

namespace {

ProblemSpec preset_spec(const char* name, int iterations) {
  ProblemSpec spec = codec::parse_problem(find_preset(name)->spec);
  spec.solver.iterations = iterations;
  return spec;
}

// What the hooks saw, in order: "k" per iteration, "restart" per restart.
struct Recorder {
  std::vector<std::string> seen;
  int last_k = -1;
  RunHooks hooks(std::function<StopRequest(int last_k)> stop = {}) {
    RunHooks h;
    h.on_iteration = [this](const IterationRecord& r) {
      seen.push_back(std::to_string(r.k));
      last_k = r.k;
    };
    h.on_restart = [this](const Restart& r) {
      seen.push_back("restart");
      CHECK(r.coordinates == Coordinates::logit);
    };
    if (stop) h.stop_requested = [this, stop] { return stop(last_k); };
    return h;
  }
};

json without_timing(json result) {
  result["stats"].erase("solve_ms");
  return result;
}

json result_doc(const JobEnd& end) {
  REQUIRE(end.solution);
  return json::parse(result_text(end.solution));
}

JobEnd ended(const SolveOutcome& o) {
  REQUIRE(std::holds_alternative<JobEnd>(o));
  return std::get<JobEnd>(o);
}

}  // namespace

TEST_CASE("run_solve: a solve that finishes succeeds with the core's result and summary") {
  const ProblemSpec spec = preset_spec("fig4a", 3);
  Recorder rec;
  const JobEnd end = ended(run_solve(spec, rec.hooks()));
  const SolveResult direct = solve(spec);
  CHECK(end.status == JobStatus::succeeded);
  CHECK_FALSE(end.error);
  REQUIRE(end.summary);
  CHECK(end.summary->solve.J == direct.J);
  CHECK(end.summary->solve.solver_status == SolveStatus::iterations);
  CHECK(end.summary->iterations == 3);
  CHECK(end.restarts == 0);
  CHECK(without_timing(result_doc(end)) == without_timing(codec::to_json(direct)));
  CHECK(rec.seen == std::vector<std::string>{"0", "1", "2", "3"});
}

TEST_CASE("run_solve: a breakdown at u_0 fails with error type breakdown and no result") {
  // Plain RK4's costate overflows at the first iterate (tests/core has the case).
  ProblemSpec spec;
  spec.problem = ProblemKind::awareness;
  spec.game.A0 = {7, 4, 3, 3};
  spec.initial = {0.5, 0.3, 0.3};
  spec.horizon = 300;
  spec.C2 = 1;
  spec.solver.iterations = 3;
  spec.solver.coordinates = Coordinates::plain;
  Recorder rec;
  const JobEnd end = ended(run_solve(spec, rec.hooks()));
  CHECK(end.status == JobStatus::failed);
  REQUIRE(end.error);
  CHECK(end.error->type == JobErrorType::breakdown);
  CHECK(end.error->detail == solve(spec).breakdown);
  CHECK(end.error->detail.find("costate overflows") != std::string::npos);
  CHECK_FALSE(end.summary);
  CHECK_FALSE(end.solution);
  CHECK(rec.seen.empty());
}

TEST_CASE("run_solve: a breakdown after sound iterates succeeds with solver_status breakdown") {
  // The solver's own status on a real result: only the mapping is under test.
  const ProblemSpec spec = preset_spec("fig4a", 2);
  SolveResult r = solve(spec);
  r.status = SolveStatus::breakdown;
  r.breakdown = "the costate overflows in plain coordinates at iteration 3";
  const JobEnd end = ended(outcome_of(spec, r, 0, StopRequest::none));
  CHECK(end.status == JobStatus::succeeded);
  CHECK_FALSE(end.error);
  REQUIRE(end.summary);
  CHECK(end.summary->solve.solver_status == SolveStatus::breakdown);
  CHECK(end.summary->breakdown == r.breakdown);
  CHECK(to_json(*end.summary)["solver_status"] == "breakdown");
  CHECK(result_doc(end)["breakdown"] == r.breakdown);
}

TEST_CASE("run_solve: a cancel keeps the best control so far and a preemption ends nothing") {
  const ProblemSpec spec = preset_spec("fig2a", 40);
  Recorder cancel;
  // Asked before every iteration: the one after k = 2 is the last.
  const JobEnd end = ended(run_solve(
      spec, cancel.hooks([](int k) { return k >= 2 ? StopRequest::cancel : StopRequest::none; })));
  CHECK(end.status == JobStatus::cancelled);
  REQUIRE(end.summary);
  CHECK(end.summary->solve.solver_status == SolveStatus::cancelled);
  CHECK(end.summary->solve.iterations_done == 3);
  CHECK(end.summary->iterations == 40);
  CHECK(result_doc(end)["history"].size() == 4);
  CHECK(cancel.seen == std::vector<std::string>{"0", "1", "2", "3"});

  Recorder preempt;
  const SolveOutcome o = run_solve(
      spec, preempt.hooks([](int k) { return k >= 1 ? StopRequest::preempt : StopRequest::none; }));
  CHECK(std::holds_alternative<Preempted>(o));
  CHECK(preempt.seen == std::vector<std::string>{"0", "1", "2"});
}

TEST_CASE("run_solve: a spec the solver refuses fails with every bad field") {
  ProblemSpec spec = preset_spec("fig4a", 2);
  spec.horizon = -1;
  spec.solver.alpha = 2;
  const JobEnd end = ended(run_solve(spec, {}));
  CHECK(end.status == JobStatus::failed);
  REQUIRE(end.error);
  CHECK(end.error->type == JobErrorType::invalid_spec);
  std::set<std::string> pointers;
  for (const auto& e : end.error->errors) pointers.insert(e.pointer);
  CHECK(pointers.count("/horizon"));
  CHECK(pointers.count("/solver/alpha"));
  CHECK_FALSE(end.summary);
}

TEST_CASE("run_solve: auto coordinates restart once in logit, and the hooks say so in order") {
  // The case: the plain attempt comes within 1e-13 of a corner at
  // k = 9, is abandoned, and the solve starts again in logit.
  const ProblemSpec spec = codec::parse_problem({{"problem", "incentive"},
                                                 {"game", {{"A0", {6, 4, 3, 3}}}},
                                                 {"initial", {{"x", 0.5}, {"n", 0.3}}},
                                                 {"horizon", 200},
                                                 {"solver", {{"iterations", 10}}}});
  Recorder rec;
  const JobEnd end = ended(run_solve(spec, rec.hooks()));
  CHECK(end.status == JobStatus::succeeded);
  CHECK(end.restarts == 1);
  REQUIRE(end.summary);
  CHECK(end.summary->coordinates == Coordinates::logit);
  CHECK(end.summary->solve.iterations_done == 10);

  auto restart = std::find(rec.seen.begin(), rec.seen.end(), "restart");
  REQUIRE(restart != rec.seen.end());
  CHECK(std::count(rec.seen.begin(), rec.seen.end(), "restart") == 1);
  const std::vector<std::string> before(rec.seen.begin(), restart);
  const std::vector<std::string> after(restart + 1, rec.seen.end());
  REQUIRE(before.size() >= 2);
  for (std::size_t k = 0; k < before.size(); ++k) CHECK(before[k] == std::to_string(k));
  CHECK(after == std::vector<std::string>{"0", "1", "2", "3", "4", "5", "6", "7", "8", "9", "10"});
}

TEST_CASE("run_solve: a cancel inside a long line search stops it, as one before it would") {
  // alpha and beta near 1 make Armijo refuse every trial (each asks for
  // almost the whole first-order gain at almost a full step): 51 of them,
  // 13 batches of 4.
  ProblemSpec spec = preset_spec("fig4a", 5);
  spec.solver.alpha = 0.999999;
  spec.solver.beta = 0.999;
  spec.solver.max_backtracks = 50;
  const SolveResult full = solve(spec);
  REQUIRE(full.status == SolveStatus::line_search_stalled);
  REQUIRE(full.stats.forward_passes == 1 + 13 * 4);

  // The first poll (before iteration 0's line search) says go on, the
  // second (before its second batch) stops it.
  int polls = 0;
  RunHooks hooks;
  hooks.stop_requested = [&] { return ++polls >= 2 ? StopRequest::cancel : StopRequest::none; };
  const JobEnd end = ended(run_solve(spec, hooks));
  CHECK(end.status == JobStatus::cancelled);
  REQUIRE(end.summary);
  CHECK(end.summary->solve.solver_status == SolveStatus::cancelled);
  CHECK(end.summary->solve.iterations_done == 0);
  const json doc = result_doc(end);
  CHECK(doc["stats"]["forward_passes"] == 1 + 4);  // one batch of trials ran, not 13
  // The same result as a cancel before the line search.
  RunHooks early;
  early.stop_requested = [] { return StopRequest::cancel; };
  json before = result_doc(ended(run_solve(spec, early)));
  before["stats"] = doc["stats"];
  CHECK(without_timing(before) == without_timing(doc));

  // A timeout stops the same way but fails, keeping the result.
  RunHooks late;
  late.stop_requested = [] { return StopRequest::timeout; };
  const JobEnd timed_out = ended(run_solve(preset_spec("fig4a", 5), late));
  CHECK(timed_out.status == JobStatus::failed);
  REQUIRE(timed_out.error);
  CHECK(timed_out.error->type == JobErrorType::timeout);
  REQUIRE(timed_out.summary);
  REQUIRE(timed_out.solution);
  CHECK(timed_out.solution->status == SolveStatus::time_limit);
  CHECK(timed_out.summary->solve.solver_status == SolveStatus::time_limit);
  CHECK(result_doc(timed_out)["status"] == "time_limit");
}

TEST_CASE("run_solve: stopped inside u_0's own passes, a job ends with no result") {
  // 50,000 intervals: the first poll is inside u_0's forward pass.
  ProblemSpec spec = preset_spec("fig2a", 5);
  spec.solver.dt = 0.002;
  auto stopped_by = [&](StopRequest why) {
    RunHooks hooks;
    hooks.stop_requested = [why] { return why; };
    return run_solve(spec, hooks);
  };
  const JobEnd cancelled = ended(stopped_by(StopRequest::cancel));
  CHECK(cancelled.status == JobStatus::cancelled);
  CHECK(!cancelled.error);
  CHECK(!cancelled.summary);
  CHECK(!cancelled.solution);

  const JobEnd timed_out = ended(stopped_by(StopRequest::timeout));
  CHECK(timed_out.status == JobStatus::failed);
  REQUIRE(timed_out.error);
  CHECK(timed_out.error->type == JobErrorType::timeout);
  CHECK(timed_out.error->detail.find("before its first iterate") != std::string::npos);
  CHECK(!timed_out.summary);

  CHECK(std::holds_alternative<Preempted>(stopped_by(StopRequest::preempt)));
}

TEST_CASE(
    "run_point: a keep = full point stopped at its deadline says time_limit in its row "
    "and its result alike") {
  const json doc = {
      {"base", {{"preset", "fig4a"}, {"overrides", {{"solver", {{"iterations", 50}}}}}}},
      {"axes", {{{"path", "/game/theta"}, {"values", {0.5}}}}},
      {"keep", "full"}};
  const codec::Sweep sweep = codec::parse_sweep(doc);
  int polls = 0;  // past u_0 and a few iterates, then the deadline
  const PointOutcome o = run_point(
      sweep, 0, [&] { return ++polls > 40 ? StopRequest::timeout : StopRequest::none; },
      std::chrono::milliseconds(1500));
  REQUIRE(std::holds_alternative<PointEnd>(o));
  const PointEnd& end = std::get<PointEnd>(o);
  CHECK(!end.ok);
  CHECK(end.row["status"] == "failed");
  CHECK(end.row["error"].get<std::string>().rfind("timeout: ", 0) == 0);
  CHECK(end.row["error"].get<std::string>().find("--job-timeout 1.5 s") != std::string::npos);
  CHECK(end.row["solver_status"] == "time_limit");
  CHECK(end.row["convergence"] == "undetermined");
  REQUIRE(!end.result.empty());
  const json result = json::parse(end.result);
  CHECK(result["status"] == "time_limit");
  CHECK(result["convergence"] == "undetermined");
  CHECK(result["convergence_reason"].get<std::string>().find("time limit") != std::string::npos);
  CHECK(result["J"] == end.row["J"]);
  CHECK(result["iterations_done"] == end.row["iterations_done"]);
}
