// The job model's names and JSON forms, a job's event ring, and retention's
// choice: the pieces of the service that hold no lock and need no server.
#include <doctest/doctest.h>

#include <set>

#include "event_ring.hpp"
#include "job.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/codec/sweep.hpp"
#include "otoc/regime.hpp"
#include "otoc/solver.hpp"
#include "otoc/validate.hpp"
#include "retention.hpp"
#include "support.hpp"

using namespace otoc;
using namespace otoc::server;
using nlohmann::json;

namespace {
ProblemSpec preset_spec(const char* name, int iterations) {
  ProblemSpec spec = codec::parse_problem(find_preset(name)->spec);
  spec.solver.iterations = iterations;
  return spec;
}
}  // namespace

TEST_CASE("model: every job status has one name that parses back, and nothing else parses") {
  std::set<std::string> names;
  for (JobStatus s : kJobStatuses) {
    CAPTURE(name(s));
    CHECK(parse_job_status(name(s)) == s);
    CHECK(job_status_names().find(name(s)) != std::string::npos);
    names.insert(name(s));
  }
  CHECK(names == std::set<std::string>{"queued", "running", "succeeded", "failed", "cancelled"});
  CHECK_FALSE(parse_job_status("requeue"));
  CHECK_FALSE(parse_job_status("Succeeded"));
  CHECK_FALSE(parse_job_status(""));
  CHECK(is_finished(JobStatus::cancelled));
  CHECK_FALSE(is_finished(JobStatus::running));
}

TEST_CASE("model: a job summary is the core's summary plus the job's, and reads back from JSON") {
  for (const char* preset : {"fig2a", "fig4a"}) {
    CAPTURE(preset);
    const ProblemSpec spec = preset_spec(preset, 3);
    const SolveResult r = solve(spec);
    const JobSummary s = JobSummary::of(spec, r);
    CHECK(s.solve.J == r.J);
    CHECK(s.solve.iterations_done == 3);
    CHECK(s.iterations == 3);
    CHECK(s.coordinates == r.coordinates);
    CHECK(s.last_iterate().k == 3);
    CHECK_FALSE(s.last_iterate().step);

    const json j = to_json(s);
    // The core's fields under the codec's names, then the job's own.
    json core = codec::to_json(s.solve);
    for (const auto& [key, value] : core.items()) CHECK(j.at(key) == value);
    CHECK(j["iterations"] == 3);
    CHECK(j["coordinates"] == name(r.coordinates));
    CHECK_FALSE(j.contains("breakdown"));
    CHECK(summary_from_json(j) == s);
    // A summary travels as text: through a dump and a parse, still equal.
    CHECK(summary_from_json(json::parse(j.dump())) == s);
  }

  // With a floor: its columns and the mean resource read back as written; a
  // summary stored before them reads back without them, not with zeros.
  ProblemSpec floored = preset_spec("fig4a", 20);
  floored.solver.method = SolverMethod::lbfgsb;
  floored.constraints.emplace().n_min = 0.05;
  const JobSummary f = JobSummary::of(floored, solve(floored));
  const json fj = to_json(f);
  REQUIRE(fj["price"].is_number());
  CHECK(fj["n_lowest"] == f.solve.n_lowest);
  CHECK(fj["n_mean"].get<double>() > 0);
  CHECK(to_json(summary_from_json(fj)) == fj);
  json before = fj;
  for (const char* key : {"n_lowest", "n_mean", "time_below_floor", "max_violation", "price"})
    before.erase(key);
  json again = to_json(summary_from_json(before));
  for (const char* key : {"n_lowest", "n_mean"}) CHECK_FALSE(again.contains(key));
  CHECK(again["price"].is_null());

  JobSummary broke = JobSummary::of(preset_spec("fig4a", 2), solve(preset_spec("fig4a", 2)));
  broke.solve.solver_status = SolveStatus::breakdown;
  broke.breakdown = "the costate overflows in plain coordinates at iteration 2";
  CHECK(to_json(broke)["breakdown"] == broke.breakdown);
  CHECK(summary_from_json(to_json(broke)) == broke);

  // The core's verdict travels with it; one stored before the verdict reads undetermined.
  JobSummary cut = JobSummary::of(preset_spec("fig4a", 3), solve(preset_spec("fig4a", 3)));
  REQUIRE(cut.solve.convergence == Convergence::not_converged);
  CHECK(to_json(cut)["convergence"] == "not_converged");
  CHECK(summary_from_json(to_json(cut)).solve.convergence == Convergence::not_converged);
  json old = to_json(cut);
  old.erase("convergence");
  CHECK(summary_from_json(old).solve.convergence == Convergence::undetermined);
  old["convergence"] = "maybe";
  CHECK_THROWS_WITH(summary_from_json(old), doctest::Contains("\"convergence\""));

  json missing = to_json(broke);
  missing.erase("regime");
  CHECK_THROWS_WITH(summary_from_json(missing), doctest::Contains("\"regime\""));
  json wrong = to_json(broke);
  wrong["solver_status"] = "exploded";
  CHECK_THROWS_WITH(summary_from_json(wrong), doctest::Contains("\"solver_status\""));
  wrong = to_json(broke);
  wrong["iterations"] = 2.5;
  CHECK_THROWS_WITH(summary_from_json(wrong), doctest::Contains("\"iterations\""));
  CHECK_THROWS(summary_from_json(json::array()));
}

TEST_CASE("model: a job error names its type and reads back from JSON") {
  JobError invalid{JobErrorType::invalid_spec, "2 field(s) are invalid", {{"/horizon", "too big"}}};
  json j = to_json(invalid);
  CHECK(j["type"] == "invalid-spec");
  CHECK(j["errors"][0]["pointer"] == "/horizon");
  CHECK(error_from_json(j) == invalid);

  JobError broke{JobErrorType::breakdown, "the costate overflows", {}};
  CHECK(to_json(broke) == json{{"type", "breakdown"}, {"detail", "the costate overflows"}});
  CHECK(error_from_json(to_json(broke)) == broke);
  CHECK_THROWS_WITH(error_from_json({{"type", "oops"}, {"detail", ""}}),
                    doctest::Contains("\"type\""));
  CHECK_THROWS_WITH(error_from_json({{"type", "breakdown"}}), doctest::Contains("\"detail\""));
}

TEST_CASE("event ring: numbers only grow and a stream that fell behind is told so") {
  EventRing ring;
  std::vector<StreamEvent> out;
  CHECK(ring.since(0, out));
  CHECK(out.empty());
  for (int i = 1; i <= 600; ++i)
    CHECK(ring.push(EventKind::iteration, {{"k", i}}) == std::uint64_t(i));
  CHECK(ring.last_seq() == 600);

  CHECK(ring.since(600, out));
  CHECK(out.empty());
  CHECK(ring.since(599, out));
  REQUIRE(out.size() == 1);
  CHECK(out[0].seq == 600);
  CHECK(out[0].data["k"] == 600);

  out.clear();
  const std::uint64_t oldest = 600 - EventRing::kCapacity + 1;  // 89
  CHECK(ring.since(oldest - 1, out));
  REQUIRE(out.size() == EventRing::kCapacity);
  for (std::size_t i = 0; i < out.size(); ++i) CHECK(out[i].seq == oldest + i);

  out.clear();
  CHECK_FALSE(ring.since(oldest - 2, out));  // event `oldest - 1` is gone
  CHECK(out.empty());
  CHECK_FALSE(ring.since(0, out));
  CHECK(std::string(name(EventKind::restart)) == "restart");
}

TEST_CASE("retention: the newest max_count finished jobs stay, and none older than max_age") {
  const std::int64_t now = 1'000'000;
  // Newest first; e finished long ago, d just now (finish order is not creation order).
  const std::vector<FinishedJob> jobs = {
      {"e", now - 1000}, {"d", now - 100}, {"c", now - 20'000}, {"b", now - 30'000}, {"a", now}};
  using Ids = std::vector<std::string>;
  CHECK(jobs_to_prune(jobs, {}, now).empty());
  CHECK(jobs_to_prune(jobs, {2, 0}, now) == Ids{"c", "b", "a"});
  CHECK(jobs_to_prune(jobs, {5, 0}, now).empty());
  CHECK(jobs_to_prune(jobs, {0, 10}, now) == Ids{"c", "b"});
  // Both: old ones go, and the count is of those that stay.
  CHECK(jobs_to_prune(jobs, {3, 10}, now) == Ids{"c", "b"});
  CHECK(jobs_to_prune(jobs, {1, 10}, now) == Ids{"d", "c", "b", "a"});
  CHECK(jobs_to_prune({}, {1, 1}, now).empty());
}

TEST_CASE("regime: a game whose derived values overflow is refused, naming the input") {
  auto pointers = [](const Game& g) {
    std::set<std::string> out;
    try {
      classify(g);
    } catch (const InvalidSpec& e) {
      for (const auto& err : e.errors()) out.insert(err.pointer);
    }
    return out;
  };
  Game ok;
  ok.A0 = {4.5, 4, 3, 3};
  CHECK(pointers(ok).empty());
  Game huge = ok;
  huge.A0 = {1e308, 1e308, -1e308, -1e308};
  CHECK(pointers(huge) == std::set<std::string>{"/game/A0"});
  Game tiny = ok;
  tiny.epsilon = 1e-300;
  CHECK(pointers(tiny) == std::set<std::string>{"/game/epsilon"});
  Game big_a1 = ok;
  big_a1.A1 = {1e308, 1, -1e308, 2};
  CHECK(pointers(big_a1) == std::set<std::string>{"/game/A1"});

  // Through the API: a 422 problem naming the field, never null or nan in the text.
  test::TestServer s;
  for (const auto& [body, pointer] : std::vector<std::pair<json, std::string>>{
           {{{"game", {{"A0", {1e308, 1e308, -1e308, -1e308}}}}}, "/game/A0"},
           {{{"game", {{"A0", {4.5, 4, 3, 3}}, {"epsilon", 1e-300}}}}, "/game/epsilon"}}) {
    auto r = test::post_json(s.http(), "/api/v1/regime", body);
    CHECK(r->status == 422);
    CHECK(r->body.find("nan") == std::string::npos);
    CHECK(r->body.find(pointer) != std::string::npos);
  }
  CHECK(test::post_json(s.http(), "/api/v1/regime", {{"game", {{"A0", {7, 4, 3, 3}}}}})->status ==
        200);
}
