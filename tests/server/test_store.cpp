// The SQLite store under the local engine: its records through the Store
// interface, its group commit, and its schema's migrations: a data
// directory of the first release opens with every job intact, and one
// written by a newer server is refused. The engine contract (both engines)
// is test_engine.cpp.
#include <doctest/doctest.h>

#include <atomic>
#include <fstream>
#include <sstream>
#include <thread>

#include "otoc/codec/codec.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/solver.hpp"
#include "sqlite_db.hpp"
#include "sqlite_schema.hpp"
#include "sqlite_store.hpp"
#include "store.hpp"
#include "stored_result.hpp"
#include "support.hpp"

using namespace otoc;
using namespace otoc::server;
using test::json;
using test::TempDir;

namespace {

using Db = test::SqliteDb;

std::string read_text(const std::filesystem::path& file) {
  std::ifstream in(file);
  REQUIRE_MESSAGE(in, "cannot read " << file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// dir/otoc.db as the first release left it (tests/server/data/store_v1.sql).
void make_v1_data_dir(const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir);
  Db(dir / "otoc.db")
      .exec(read_text(std::filesystem::path(OTOC_SERVER_TEST_DATA) / "store_v1.sql"));
}

JobRecord new_record(const std::string& id, const std::string& key = "") {
  JobRecord r;
  r.id = id;
  r.problem = ProblemKind::propaganda;
  r.request = R"({"preset":"fig4a"})";
  r.spec = codec::to_json(codec::parse_problem(find_preset("fig4a")->spec)).dump();
  r.idempotency_key = key;
  r.created_ms = 1'700'000'000'000;
  return r;
}

}  // namespace

TEST_CASE("store: records go in and come back as they were") {
  {
    const auto open = [](const std::filesystem::path& dir) { return open_sqlite_store(dir); };
    TempDir dir;
    ProblemSpec spec = codec::parse_problem(find_preset("fig4a")->spec);
    spec.solver.iterations = 2;
    const SolveResult solved = solve(spec);
    const StoredResult result = compact(solved);
    {
      auto store = open(dir.path);
      CHECK(store->healthy());
      store->insert(new_record("01A", "key-a"));
      store->insert(new_record("01B"));
      store->insert(new_record("01C"));
      CHECK_THROWS_AS(store->insert(new_record("01D", "key-a")), StoreError);  // key taken

      store->mark_running("01A", 1'700'000'000'500);
      JobRecord a = new_record("01A", "key-a");
      a.status = JobStatus::succeeded;
      a.started_ms = 1'700'000'000'500;
      a.finished_ms = 1'700'000'001'000;
      a.summary = JobSummary::of(spec, solved);
      a.restarts = 1;
      store->finish(a, result);

      store->mark_running("01B", 1'700'000'000'600);
      JobRecord b = new_record("01B");
      b.status = JobStatus::failed;
      b.finished_ms = 1'700'000'002'000;
      b.error = JobError{JobErrorType::invalid_spec, "bad", {{"/horizon", "must be > 0"}}};
      store->finish(b, {});

      store->mark_running("01C", 1'700'000'000'700);
      store->requeue("01C");
    }
    auto store = open(dir.path);  // reopened: everything was durable
    auto rows = store->load_all();
    REQUIRE(rows.size() == 3);
    CHECK(rows[0].id == "01A");
    CHECK(rows[0].status == JobStatus::succeeded);
    CHECK(rows[0].problem == ProblemKind::propaganda);
    CHECK(rows[0].idempotency_key == "key-a");
    CHECK(rows[0].attempts == 1);
    CHECK(rows[0].restarts == 1);
    CHECK(rows[0].started_ms == 1'700'000'000'500);
    CHECK(rows[0].finished_ms == 1'700'000'001'000);
    REQUIRE(rows[0].summary);
    CHECK(*rows[0].summary == JobSummary::of(spec, solved));
    CHECK_FALSE(rows[0].error);
    REQUIRE(store->result("01A"));
    CHECK(store->result("01A")->doc == result.doc);
    CHECK(store->result("01A")->u == result.u);
    CHECK(store->result("01A")->legacy.empty());

    CHECK(rows[1].status == JobStatus::failed);
    REQUIRE(rows[1].error);
    CHECK(rows[1].error->errors.at(0).pointer == "/horizon");
    CHECK_FALSE(rows[1].summary);
    CHECK_FALSE(store->result("01B"));

    CHECK(rows[2].status == JobStatus::queued);
    CHECK(rows[2].started_ms == 0);
    CHECK(rows[2].attempts == 1);
    CHECK(rows[2].spec == new_record("01C").spec);

    store->remove({"01A", "01C"});
    rows = store->load_all();
    REQUIRE(rows.size() == 1);
    CHECK(rows[0].id == "01B");
    CHECK_FALSE(store->result("01A"));
  }
}

TEST_CASE("store: in a burst of writes one that fails undoes none of the others") {
  {
    TempDir dir;
    auto store = open_sqlite_store(dir.path);
    // Many writers at once share group commits; two of them want one key.
    std::vector<std::thread> writers;
    std::atomic<int> refused{0};
    for (int i = 0; i < 16; ++i)
      writers.emplace_back([&, i] {
        const std::string key = i < 2 ? "shared" : "key-" + std::to_string(i);
        try {
          store->insert(new_record("02" + std::string(1, char('A' + i)), key));
        } catch (const StoreError&) {
          ++refused;
        }
      });
    for (auto& t : writers) t.join();
    CHECK(refused == 1);
    CHECK(store->load_all().size() == 15);
  }
}

TEST_CASE("store: a data directory of the first release opens with every job intact") {
  TempDir dir;
  const auto data = dir.path / "data";
  make_v1_data_dir(data);
  // What the first release stored, read below the interface before any migration.
  const auto before = Db(data / "otoc.db")
                          .rows(
                              "SELECT id, status, problem, request, spec, idempotency_key,"
                              " created_ms, started_ms, finished_ms, attempts, result,"
                              " summary, json_extract(error, '$.detail')"
                              " FROM jobs ORDER BY id");
  REQUIRE(before.size() == 8);
  std::set<std::string> statuses;
  for (const auto& row : before) statuses.insert(row[1]);
  REQUIRE(statuses ==
          std::set<std::string>{"queued", "running", "succeeded", "failed", "cancelled"});
  CHECK(Db(data / "otoc.db").rows("PRAGMA user_version")[0][0] == "0");

  {
    auto store = open_sqlite_store(data);
    auto rows = store->load_all();
    REQUIRE(rows.size() == before.size());
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const auto& was = before[i];
      const JobRecord& r = rows[i];
      CAPTURE(r.id);
      CHECK(r.id == was[0]);
      CHECK(name(r.status) == was[1]);
      CHECK(name(r.problem) == was[2]);
      CHECK(r.request == was[3]);
      CHECK(r.spec == was[4]);
      CHECK(r.idempotency_key == was[5]);
      CHECK(std::to_string(r.created_ms) == was[6]);
      CHECK((r.started_ms ? std::to_string(r.started_ms) : "") == was[7]);
      CHECK((r.finished_ms ? std::to_string(r.finished_ms) : "") == was[8]);
      CHECK(std::to_string(r.attempts) == was[9]);
      CHECK(r.restarts == 0);
      // The result document is kept byte for byte.
      CHECK(store->result(r.id).value_or(StoredResult{}).legacy == was[10]);
      // Each summary rebuilt from its result: the same J, and the core's numbers.
      CHECK(r.summary.has_value() == !was[11].empty());
      if (r.summary) {
        const json result = json::parse(was[10]);
        CHECK(r.summary->solve.J == result["J"].get<double>());
        CHECK(r.summary->solve.J == json::parse(was[11])["J"].get<double>());
        CHECK(r.summary->solve.iterations_done == result["iterations_done"]);
        CHECK(name(r.summary->solve.solver_status) == result["status"]);
        CHECK(r.summary->solve.x_T == result["trajectory"]["x"].back().get<double>());
        CHECK(r.summary->solve.regime != "");
        CHECK(r.summary->coordinates == Coordinates::plain);
        CHECK(r.summary->iterations == json::parse(r.spec)["solver"]["iterations"].get<int>());
        // The first release wrote no gradient_norm: not known, so null, never 0.
        REQUIRE_FALSE(result.contains("gradient_norm"));
        CHECK_FALSE(r.summary->gradient_norm_known);
        CHECK(to_json(*r.summary)["gradient_norm"].is_null());
      }
      // The breakdown, once a "solver-error", is a breakdown now.
      CHECK(r.error.has_value() == !was[12].empty());
      if (r.error) {
        CHECK(r.error->type == JobErrorType::breakdown);
        CHECK("numerical breakdown: " + r.error->detail == was[12]);
      }
    }
  }
  CHECK(Db(data / "otoc.db").rows("PRAGMA user_version")[0][0] ==
        std::to_string(sqlite::schema_version()));

  // The server on it: finished jobs answer, unfinished ones run again.
  test::TestServer s(dir.path, [](auto& c) { c.workers = 1; });
  json list = test::body_of(s.http().Get("/api/v1/jobs?limit=100"));
  REQUIRE(list["jobs"].size() == before.size());
  for (const auto& row : before) {
    CAPTURE(row[0]);
    if (row[1] == "succeeded" || row[1] == "cancelled" || row[1] == "failed") {
      json job = test::body_of(s.http().Get(("/api/v1/jobs/" + row[0]).c_str()));
      CHECK(job["status"] == row[1]);
      if (!row[11].empty()) {
        REQUIRE(job.contains("summary"));
        CHECK(job["summary"]["gradient_norm"].is_null());
      }
      auto r = s.http().Get(("/api/v1/jobs/" + row[0] + "/result").c_str());
      REQUIRE(r);
      // No result: 409 for a job cancelled before it ran, 404 for a failed one.
      CHECK(r->status == (row[10].empty() ? (row[1] == "cancelled" ? 409 : 404) : 200));
      if (!row[10].empty()) CHECK(r->body == row[10]);
    }
    if (row[1] == "running") {
      // Interrupted by the first release's kill -9: started again, then cancelled.
      json job =
          test::wait_job(s.http(), row[0], [](const json& j) { return j["status"] == "running"; });
      CHECK(job["attempts"] == std::stoi(row[9]) + 1);
      CHECK(s.http().Delete(("/api/v1/jobs/" + row[0]).c_str())->status == 202);
      CHECK(test::wait_job(s.http(), row[0], test::is_finished)["status"] == "cancelled");
    }
  }
  for (const auto& row : before)
    if (row[1] == "queued")
      CHECK(test::wait_job(s.http(), row[0], test::is_finished)["status"] == "succeeded");
}

TEST_CASE("store: a database of a newer schema is refused, untouched, with a clear message") {
  TempDir dir;
  const int newer = sqlite::schema_version() + 1;
  Db(dir.path / "otoc.db").exec("PRAGMA user_version = " + std::to_string(newer));
  const std::string expected = "has schema version " + std::to_string(newer) +
                               ", newer than this otoc-server knows (" +
                               std::to_string(sqlite::schema_version()) + ")";
  CHECK_THROWS_WITH_AS(open_sqlite_store(dir.path), doctest::Contains(expected.c_str()),
                       StoreError);
  // The server itself refuses to start on it, with the same words.
  otoc::server::Config config = test::test_config(dir.path / "root");
  config.data_dir = dir.path.string();
  CHECK_THROWS_WITH(otoc::server::App{config}, doctest::Contains(expected.c_str()));
  Db db(dir.path / "otoc.db");
  CHECK(db.rows("PRAGMA user_version")[0][0] == std::to_string(newer));
  CHECK(db.rows("SELECT name FROM sqlite_master").empty());
}

TEST_CASE("store: migrations are numbered 1, 2, ... and a new database starts at the newest") {
  int expected = 1;
  for (const auto& m : sqlite::migrations()) CHECK(m.version == expected++);
  TempDir dir;
  open_sqlite_store(dir.path);
  CHECK(Db(dir.path / "otoc.db").rows("PRAGMA user_version")[0][0] ==
        std::to_string(sqlite::schema_version()));
  open_sqlite_store(dir.path);  // and opening it again changes nothing
  CHECK(Db(dir.path / "otoc.db").rows("PRAGMA user_version")[0][0] ==
        std::to_string(sqlite::schema_version()));
}

namespace {

// The whole document of a solve, as the API sent it when results were
// stored whole, and as it sends it now: recomputed from the compact form.
void check_round_trip(const std::string& what, const ProblemSpec& spec) {
  CAPTURE(what);
  const SolveResult solved = solve(spec);
  REQUIRE(solved.has_solution());
  const std::string whole =
      codec::to_json(solved).dump(-1, ' ', false, json::error_handler_t::replace);
  const StoredResult stored = compact(solved);
  const Expanded expanded = expand(spec, stored);
  CHECK(expanded.gradient_norm_known);
  const auto again = std::make_shared<const SolveResult>(expanded.result);
  CHECK(result_text(again) == whole);
  // Stored: the control, some hundreds of bytes per iterate, and a floor's
  // multipliers (which u does not determine).
  CHECK(stored.u.size() == solved.u.size());
  const std::size_t multipliers = solved.constraints ? solved.constraints->multipliers.size() : 0;
  CHECK(stored.doc.size() < 500 + 200 * solved.history.size() + 25 * multipliers);
}

}  // namespace

TEST_CASE(
    "store: a compact result stored before the verdict is judged on read, by the core's rule") {
  ProblemSpec spec = codec::parse_problem(find_preset("fig4a")->spec);
  spec.solver.iterations = 3;
  spec.after_horizon = 0;
  const SolveResult solved = solve(spec);
  REQUIRE(solved.convergence == Convergence::not_converged);
  StoredResult stored = compact(solved);
  json doc = json::parse(stored.doc);
  CHECK(doc["convergence"] == "not_converged");
  doc.erase("convergence");
  doc.erase("convergence_reason");
  stored.doc = doc.dump();
  const SolveResult old = expand(spec, stored).result;
  CHECK(old.convergence == Convergence::not_converged);
  CHECK(old.convergence_reason == solved.convergence_reason);
}

TEST_CASE(
    "store: a compact result stored without gradient_norm reads back with it null, never "
    "made up") {
  // What otoc 0.1.0 stored before it kept gradient_norm (and the verdict).
  auto stored_before = [](const ProblemSpec& spec) {
    const SolveResult solved = solve(spec);
    StoredResult stored = compact(solved);
    json doc = json::parse(stored.doc);
    for (const char* key : {"gradient_norm", "convergence", "convergence_reason"}) doc.erase(key);
    stored.doc = doc.dump();
    return std::make_pair(solved, stored);
  };
  ProblemSpec hill = codec::parse_problem(find_preset("fig4a")->spec);
  hill.solver.iterations = 3;
  hill.after_horizon = 0;
  const auto [solved, stored] = stored_before(hill);
  REQUIRE(solved.gradient_norm > 0);
  const Expanded read = expand(hill, stored);
  CHECK_FALSE(read.gradient_norm_known);
  const json doc = result_json(read.result, std::nullopt, read.gradient_norm_known);
  CHECK(doc["gradient_norm"].is_null());
  // The streamed text is the same document.
  const auto shared = std::make_shared<const SolveResult>(read.result);
  ResultWriter w(shared, std::nullopt, read.gradient_norm_known);
  std::string text;
  while (w.next(text)) {
  }
  CHECK(json::parse(text) == doc);
  // hill_climb's verdict does not rest on gradient_norm: judged as when solved.
  CHECK(read.result.convergence == solved.convergence);
  CHECK(read.result.convergence_reason == solved.convergence_reason);

  // lbfgsb's does: nothing is claimed, and the reason says why.
  ProblemSpec quasi = hill;
  quasi.solver.method = SolverMethod::lbfgsb;
  quasi.solver.iterations = 40;
  const auto [solved_q, stored_q] = stored_before(quasi);
  REQUIRE(solved_q.convergence == Convergence::converged);
  const Expanded read_q = expand(quasi, stored_q);
  CHECK_FALSE(read_q.gradient_norm_known);
  CHECK(read_q.result.convergence == Convergence::undetermined);
  CHECK(read_q.result.convergence_reason.find("without its gradient_norm") != std::string::npos);

  // A summary without it says null, and reads back the same.
  JobSummary summary = JobSummary::of(hill, read.result);
  summary.gradient_norm_known = false;
  const json j = to_json(summary);
  CHECK(j["gradient_norm"].is_null());
  CHECK(summary_from_json(j) == summary);
  json absent = j;
  absent.erase("gradient_norm");
  CHECK_FALSE(summary_from_json(absent).gradient_norm_known);
  CHECK(summary_from_json(to_json(JobSummary::of(hill, solved))).gradient_norm_known);
}

TEST_CASE("store: a result recomputed from its compact form is the same document, bit for bit") {
  for (const auto& p : presets()) {
    if (p.kind != "solve") continue;
    ProblemSpec spec = codec::parse_problem(p.spec);
    spec.solver.iterations = std::min(spec.solver.iterations, 6);
    check_round_trip(p.name, spec);
    spec.solver.coordinates = Coordinates::logit;
    check_round_trip(p.name + " in logit", spec);
  }
  ProblemSpec after = codec::parse_problem(find_preset("fig2b")->spec);  // sign feedback
  after.solver.iterations = 3;
  after.after_horizon = 20;
  check_round_trip("fig2b with a continuation", after);
  ProblemSpec none = codec::parse_problem(find_preset("fig4a")->spec);
  none.solver.iterations = 0;
  check_round_trip("fig4a with no iteration", none);
  // Sensitivities, recomputed along the replayed forward pass.
  for (const char* name : {"fig2a", "fig4a"}) {
    ProblemSpec sens = codec::parse_problem(find_preset(name)->spec);
    sens.solver.iterations = 3;
    sens.solver.sensitivities = true;
    check_round_trip(std::string(name) + " with sensitivities", sens);
  }
  // A floor: its multipliers and price kept, its sensitivities those of the Lagrangian.
  ProblemSpec floor = codec::parse_problem(find_preset("fig4a")->spec);
  floor.solver.method = SolverMethod::lbfgsb;
  floor.solver.sensitivities = true;
  floor.constraints = Constraints{0.2, false, std::nullopt};
  check_round_trip("fig4a with a floor of 0.2", floor);
  // Auto coordinates restarting in logit (test_run_solve has the case).
  check_round_trip("auto falling back to logit",
                   codec::parse_problem({{"problem", "incentive"},
                                         {"game", {{"A0", {6, 4, 3, 3}}}},
                                         {"initial", {{"x", 0.5}, {"n", 0.3}}},
                                         {"horizon", 200},
                                         {"solver", {{"iterations", 10}}}}));
}

TEST_CASE("store: a fig4a job takes under 100 KB, and health answers while a large read runs") {
  TempDir dir;
  ProblemSpec spec = codec::parse_problem(find_preset("fig4a")->spec);
  const SolveResult solved = solve(spec);
  auto store = open_sqlite_store(dir.path);
  JobRecord r = new_record("01A");
  store->insert(r);
  r.status = JobStatus::succeeded;
  r.finished_ms = r.created_ms + 1;
  r.summary = JobSummary::of(spec, solved);
  store->finish(r, compact(solved));
  {
    Db db(dir.path / "otoc.db");
    const auto bytes = std::stol(db.rows(
        "SELECT sum(length(id) + length(status) + length(problem) + length(request) + length(spec)"
        " + coalesce(length(summary), 0) + coalesce(length(solution), 0)"
        " + coalesce(length(control), 0) + 64) FROM jobs")[0][0]);
    MESSAGE("stored bytes of a fig4a job: " << bytes);
    CHECK(bytes < 100'000);
  }

  // A result stored whole at 60 MB (as schema 3 did, and a maximum grid
  // did at 210 MB): reading it takes a while, health meanwhile does not.
  JobRecord big = new_record("01B");
  store->insert(big);
  big.status = JobStatus::succeeded;
  big.finished_ms = big.created_ms + 1;
  store->finish(big, StoredResult{std::string(60'000'000, '1'), "", {}});
  std::atomic<bool> reading{true};
  std::atomic<int> reads{0};
  std::vector<std::thread> readers;
  for (int t = 0; t < 2; ++t)
    readers.emplace_back([&] {
      while (reading) {
        CHECK(store->result("01B")->legacy.size() == 60'000'000);
        ++reads;
      }
    });
  double slowest_ms = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(1500);
  while (std::chrono::steady_clock::now() < until) {
    const auto t0 = std::chrono::steady_clock::now();
    CHECK(store->healthy());
    slowest_ms = std::max(
        slowest_ms,
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  reading = false;
  for (auto& t : readers) t.join();
  const double read_ms = 2 * 1500.0 / std::max(1, reads.load());
  MESSAGE("reads of 60 MB: " << reads << " (" << read_ms
                             << " ms each), slowest health check: " << slowest_ms << " ms");
  CHECK(reads >= 2);
  // Queued behind the reads, the slowest of some 300 checks would wait about
  // a whole read. The bound scales with the read's own time, so a loaded
  // machine (which slows both) does not fail it, and 50 ms stays the floor.
  CHECK(slowest_ms < std::max(50.0, read_ms / 2));
}
