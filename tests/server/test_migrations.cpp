// What the server of commit 490144a left behind, opened by this one: a SQLite
// data directory (schema 4) and a PostgreSQL database, each with a job in
// every status and sweeps finished, cancelled and unfinished, made by
// tests/server/data/make_store_490144a.sh and kept as dumps. Every job and
// sweep answers as stored, finished results replay to today's core's
// numbers, Idempotency-Keys still name their first request, and what was
// running or queued runs again. The first release's data directory is
// test_store.cpp's.
#include <doctest/doctest.h>

#include <fstream>
#include <sstream>

#include "otoc/codec/codec.hpp"
#include "otoc/solver.hpp"
#include "pg_schema.hpp"
#include "pg_support.hpp"
#include "sqlite_db.hpp"
#include "sqlite_schema.hpp"
#include "support.hpp"

using namespace otoc;
using test::body_of;
using test::json;

namespace {

using Rows = std::vector<std::vector<std::string>>;

std::string fixture(const std::string& name) {
  const auto file = std::filesystem::path(OTOC_SERVER_TEST_DATA) / name;
  std::ifstream in(file);
  REQUIRE_MESSAGE(in, "cannot read " << file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// What the old store held, read below the interface before this server
// opened it (the same queries on both databases).
struct Held {
  Rows jobs, sweeps, points;
};
template <typename Query>
Held read_held(Query query) {
  Held h{query("SELECT id, status, request, coalesce(idempotency_key, ''), attempts"
               " FROM jobs ORDER BY id"),
         query("SELECT id, status, request, coalesce(idempotency_key, ''), points"
               " FROM sweeps ORDER BY id"),
         query("SELECT sweep_id, idx, status, \"row\", coalesce(result, '')"
               " FROM sweep_points ORDER BY sweep_id, idx")};
  std::multiset<std::string> statuses;
  for (const auto& j : h.jobs) statuses.insert(j[1]);
  REQUIRE(statuses == std::multiset<std::string>{"cancelled", "cancelled", "failed", "queued",
                                                 "running", "succeeded", "succeeded", "succeeded"});
  REQUIRE(h.sweeps.size() == 4);
  REQUIRE(h.points.size() == 10);
  return h;
}

std::string get(httplib::Client& c, const std::string& path, int status = 200) {
  auto r = c.Get(path.c_str());
  REQUIRE(r);
  CHECK_MESSAGE(r->status == status, path << ": " << r->body);
  return r->body;
}

// The checks, the same on either store.
void check_opened(test::TestServer& s, const Held& was) {
  auto& c = s.http();
  const json list = body_of(c.Get("/api/v1/jobs?limit=100"));
  CHECK(list["jobs"].size() == was.jobs.size());
  std::string running;
  int attempts = 0;
  for (const auto& row : was.jobs) {
    const std::string &id = row[0], &status = row[1];
    CAPTURE(id);
    CAPTURE(status);
    const json job = json::parse(get(c, "/api/v1/jobs/" + id));
    if (status == "running") {
      running = id;  // interrupted by the kill -9: queued again (rescued), and run first
      attempts = std::stoi(row[4]);
      continue;
    }
    if (status == "queued") continue;
    CHECK(job["status"] == status);
    CHECK(job["attempts"] == std::stoi(row[4]));
    const auto result = c.Get(("/api/v1/jobs/" + id + "/result").c_str());
    REQUIRE(result);
    if (status == "failed") {
      CHECK(result->status == 404);
      CHECK(job["error"]["type"] == "breakdown");
    } else if (status == "cancelled" && job.value("summary", json()).is_null()) {
      CHECK(result->status == 409);  // cancelled while queued
    } else {
      // The compact form replays to what today's core gives for the spec:
      // the same control, J and trajectory, bit for bit.
      REQUIRE(result->status == 200);
      const json doc = json::parse(result->body);
      CHECK(doc["J"] == job.at("summary").at("J"));
      if (status == "succeeded") {
        const ProblemSpec spec =
            codec::parse_problem(json::parse(get(c, "/api/v1/jobs/" + id + "/spec")));
        const json fresh = codec::to_json(solve(spec));
        for (const char* member :
             {"J", "theta", "gradient_norm", "status", "history", "trajectory", "after"})
          CHECK_MESSAGE(doc[member] == fresh[member], member);
      }
    }
    if (!row[3].empty()) {  // its key still names it
      auto again =
          c.Post("/api/v1/jobs", {{"Idempotency-Key", row[3]}}, row[2], "application/json");
      REQUIRE(again);
      CHECK(again->status == 202);
      CHECK(again->get_header_value("Idempotent-Replayed") == "true");
      CHECK(json::parse(again->body)["id"] == id);
    }
  }
  REQUIRE(!running.empty());
  for (const auto& row : was.sweeps) {
    const std::string &id = row[0], &status = row[1];
    CAPTURE(id);
    const json sweep = json::parse(get(c, "/api/v1/sweeps/" + id));
    CHECK(sweep["points"] == std::stoi(row[4]));
    if (status == "queued") continue;
    CHECK(sweep["status"] == status);
    std::size_t stored = 0;
    for (const auto& p : was.points) {
      if (p[0] != id) continue;
      ++stored;
      const std::string path = "/api/v1/sweeps/" + id + "/points/" + p[1];
      const json point = json::parse(get(c, path));
      CHECK(point["status"] == p[2]);
      CHECK(point["summary"] == json::parse(p[3]));
      if (!p[4].empty()) CHECK(get(c, path + "/result") == p[4]);  // keep = full: as stored
    }
    CHECK(sweep["counts"]["succeeded"].get<std::size_t>() == stored);
    if (!row[3].empty()) {
      auto again =
          c.Post("/api/v1/sweeps", {{"Idempotency-Key", row[3]}}, row[2], "application/json");
      REQUIRE(again);
      CHECK(again->status == 202);
      CHECK(json::parse(again->body)["id"] == id);
    }
  }
  // What was running runs again (this attempt counted); cancelled, the
  // queued job and then the queued sweep run to their end.
  const json job = test::wait_job(c, running, [&](const json& j) {
    return j["status"] == "running" && j["attempts"] == attempts + 1;
  });
  CHECK(job["attempts"] == attempts + 1);
  CHECK(c.Delete(("/api/v1/jobs/" + running).c_str())->status == 202);
  CHECK(test::wait_job(c, running, test::is_finished)["status"] == "cancelled");
  for (const auto& row : was.jobs)
    if (row[1] == "queued")
      CHECK(test::wait_job(c, row[0], test::is_finished)["status"] == "succeeded");
  for (const auto& row : was.sweeps) {
    if (row[1] != "queued") continue;
    json sweep;
    for (int i = 0; i < 400; ++i) {
      sweep = json::parse(get(c, "/api/v1/sweeps/" + row[0]));
      if (sweep["status"] == "succeeded") break;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    CHECK_MESSAGE(sweep["status"] == "succeeded", "the queued sweep did not run: " << sweep);
    CHECK(sweep["counts"]["succeeded"] == std::stoi(row[4]));
  }
}

}  // namespace

TEST_CASE("migrations: a SQLite data directory of 490144a opens with every job and sweep") {
  test::TempDir dir;
  const auto data = dir.path / "data";
  std::filesystem::create_directories(data);
  Held was;
  {
    test::SqliteDb db(data / "otoc.db");
    db.exec(fixture("store_490144a.sql"));
    REQUIRE(db.rows("PRAGMA user_version")[0][0] == "4");
    was = read_held([&](const std::string& sql) { return db.rows(sql); });
  }
  {
    test::TestServer s(dir.path, [](auto& c) { c.workers = 1; });
    check_opened(s, was);
  }
  CHECK(test::SqliteDb(data / "otoc.db").rows("PRAGMA user_version")[0][0] ==
        std::to_string(server::sqlite::schema_version()));
}

TEST_CASE("migrations: a PostgreSQL database of 490144a opens with every job and sweep") {
  const std::string url = test::pg::fresh_database();
  test::pg::query(url, fixture("pg_490144a.sql"));
  auto query = [&](const std::string& sql) { return test::pg::query(url, sql); };
  REQUIRE(query("SELECT max(version) FROM schema_migrations")[0][0] == "6");
  const Held was = read_held(query);
  {
    // Nothing is rescued until a lease after PostgreSQL started (its
    // restart grace), and the fixture may have started it a moment ago: a
    // short lease lets the stored running job come back within the waits.
    test::TestServer s([&](auto& c) {
      c.database_url = url;
      c.workers = 1;
      c.lease_seconds = 2;
    });
    check_opened(s, was);
  }
  CHECK(query("SELECT max(version) FROM schema_migrations")[0][0] ==
        std::to_string(server::pg::schema_version()));
}
