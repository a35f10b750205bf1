// The PostgreSQL engine below and above its interface: its migrations
// (numbered, under an advisory lock, a newer database refused), any number
// of servers per database, the API on it, and its recovery when PostgreSQL
// stops or restarts under a running server. The engine contract itself
// runs against both engines in test_engine.cpp.
#include <doctest/doctest.h>

#include <thread>

#include <pqxx/pqxx>

#include "engine.hpp"
#include "pg_engine.hpp"
#include "pg_schema.hpp"
#include "pg_support.hpp"
#include "support.hpp"

using namespace otoc::server;
using test::json;

namespace {

test::TestServer pg_server(const std::string& url, const std::filesystem::path* root = nullptr) {
  auto tweak = [url](Config& c) {
    c.database_url = url;
    c.workers = 1;
  };
  if (root) return test::TestServer(*root, tweak);
  return test::TestServer(tweak);
}

std::string applied(const std::string& url) {
  std::string out;
  for (const auto& row : test::pg::query(url, "SELECT version FROM schema_migrations ORDER BY 1"))
    out += (out.empty() ? "" : ",") + row[0];
  return out;
}

}  // namespace

TEST_CASE("postgres: migrations are numbered 1, 2, ..., recorded once, and run under a lock") {
  int expected = 1;
  for (const auto& m : pg::migrations()) CHECK(m.version == expected++);
  std::string all;
  for (int v = 1; v <= pg::schema_version(); ++v) all += (v == 1 ? "" : ",") + std::to_string(v);

  const std::string url = test::pg::fresh_database();
  // Servers starting together on a new database: each migration runs once,
  // the others wait for it (without the lock one fails on CREATE TABLE).
  std::vector<std::thread> starters;
  std::vector<std::string> errors(4);
  for (std::size_t i = 0; i < errors.size(); ++i)
    starters.emplace_back([&, i] {
      try {
        pqxx::connection c(url);
        pg::migrate(c, "test");
      } catch (const std::exception& e) {
        errors[i] = e.what();
      }
    });
  for (auto& t : starters) t.join();
  for (const auto& e : errors) CHECK(e == "");
  CHECK(applied(url) == all);
  open_pg_engine(url, {});  // and opening it again changes nothing
  CHECK(applied(url) == all);
}

TEST_CASE("postgres: a database of a newer schema is refused, untouched, with a clear message") {
  const std::string url = test::pg::fresh_database();
  const int newer = pg::schema_version() + 1;
  test::pg::query(url,
                  "CREATE TABLE schema_migrations (version INTEGER PRIMARY KEY, about TEXT NOT "
                  "NULL, applied_at TIMESTAMPTZ NOT NULL DEFAULT now());"
                  "INSERT INTO schema_migrations (version, about) VALUES (" +
                      std::to_string(newer) + ", 'from the future')");
  const std::string expected = "has schema version " + std::to_string(newer) +
                               ", newer than this otoc-server knows (" +
                               std::to_string(pg::schema_version()) + ")";
  CHECK_THROWS_WITH_AS(open_pg_engine(url, {}), doctest::Contains(expected.c_str()), StoreError);
  test::TempDir root;
  Config config = test::test_config(root.path);
  config.database_url = url;
  CHECK_THROWS_WITH(App{config}, doctest::Contains(expected.c_str()));
  CHECK(applied(url) == std::to_string(newer));
  CHECK(test::pg::query(url, "SELECT to_regclass('jobs') IS NULL")[0][0] == "t");
}

TEST_CASE("postgres: any number of servers open one database together") {
  const std::string url = test::pg::fresh_database();
  auto first = open_pg_engine(url, {});
  auto second = open_pg_engine(url, {});  // nodes share it: no lock keeps one out
  CHECK(first->healthy());
  CHECK(second->healthy());
}

TEST_CASE("postgres: an unreachable database at start is a clear error without its password") {
  const std::string url = test::pg::admin_url();
  const std::string port = url.substr(url.rfind(':') + 1, url.rfind('/') - url.rfind(':') - 1);
  // A port nothing listens on: the cluster's own, plus one, is free enough.
  const std::string wrong = "postgresql://otoc:s3cret@127.0.0.1:" +
                            std::to_string(std::stoi(port) == 65535 ? 1 : std::stoi(port) + 1) +
                            "/otoc";
  CHECK_THROWS_WITH_AS(open_pg_engine(wrong, {}),
                       doctest::Contains("cannot connect to the PostgreSQL database "
                                         "postgresql://otoc:***@127.0.0.1:"),
                       StoreError);
  try {
    open_pg_engine(wrong, {});
  } catch (const StoreError& e) {
    CHECK(std::string(e.what()).find("s3cret") == std::string::npos);
  }
  CHECK(redact_database_url("postgresql://u:p@h/d") == "postgresql://u:***@h/d");
  CHECK(redact_database_url("postgresql://u@h:5432/d") == "postgresql://u@h:5432/d");
}

TEST_CASE("postgres: the API on PostgreSQL: submit, status, result, delete, sweep, restart") {
  const std::string url = test::pg::fresh_database();
  test::TempDir root;
  std::string job_id, sweep_id, result;
  {
    auto s = pg_server(url, &root.path);
    job_id = test::submit(s.http(), test::quick_spec("fig4a", 3));
    json job = test::wait_job(s.http(), job_id, test::is_finished);
    CHECK(job["status"] == "succeeded");
    auto r = s.http().Get(("/api/v1/jobs/" + job_id + "/result").c_str());
    REQUIRE(r);
    CHECK(r->status == 200);
    result = r->body;
    CHECK(json::parse(result)["status"].is_string());

    // Idempotency keys are the database's too.
    httplib::Headers key = {{"Idempotency-Key", "pg-key-1"}};
    auto first = test::post_json(s.http(), "/api/v1/jobs", test::quick_spec("fig4a", 2), key);
    CHECK(first->status == 202);
    auto again = test::post_json(s.http(), "/api/v1/jobs", test::quick_spec("fig4a", 2), key);
    CHECK(again->status == 202);
    CHECK(again->get_header_value("Idempotent-Replayed") == "true");
    CHECK(test::body_of(again)["id"] == test::body_of(first)["id"]);
    const std::string doomed = test::body_of(first)["id"];
    test::wait_job(s.http(), doomed, test::is_finished);
    CHECK(s.http().Delete(("/api/v1/jobs/" + doomed).c_str())->status == 204);

    json sweep = {{"base", {{"preset", "fig4a"}, {"overrides", {{"solver", {{"iterations", 2}}}}}}},
                  {"axes", {{{"path", "/game/theta"}, {"linspace", {0.3, 0.9, 3}}}}}};
    auto res = test::post_json(s.http(), "/api/v1/sweeps", sweep);
    REQUIRE(res->status == 202);
    sweep_id = test::body_of(res)["id"];
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    json body;
    while (std::chrono::steady_clock::now() < deadline) {
      body = test::body_of(s.http().Get(("/api/v1/sweeps/" + sweep_id).c_str()));
      if (body["status"] == "succeeded") break;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    REQUIRE(body["status"] == "succeeded");
  }
  // What the database holds, below the API: the job, its result, the points.
  CHECK(test::pg::query(url, "SELECT status FROM jobs WHERE id = '" + job_id + "'")[0][0] ==
        "succeeded");
  CHECK(test::pg::query(url, "SELECT count(*) FROM jobs")[0][0] == "1");  // the other deleted
  CHECK(test::pg::query(url, "SELECT count(*) FROM sweep_points WHERE sweep_id = '" + sweep_id +
                                 "' AND status = 'succeeded'")[0][0] == "3");

  // A new server on the same database (and another data directory) answers
  // for everything the first one stored.
  auto s = pg_server(url);
  CHECK(test::body_of(s.http().Get(("/api/v1/jobs/" + job_id).c_str()))["status"] == "succeeded");
  auto r = s.http().Get(("/api/v1/jobs/" + job_id + "/result").c_str());
  REQUIRE(r);
  CHECK(r->body == result);
  json sweep = test::body_of(s.http().Get(("/api/v1/sweeps/" + sweep_id).c_str()));
  CHECK(sweep["status"] == "succeeded");
  CHECK(sweep["counts"]["succeeded"] == 3);
  json health = test::body_of(s.http().Get("/api/v1/health"));
  CHECK(health["store"] == "ok");
}

// One cluster of its own for both (an initdb takes seconds): stopped, then restarted.
TEST_CASE(
    "postgres: while the database is down the API answers 503, recovers by itself, and a "
    "restart under running jobs loses no acknowledged job") {
  test::pg::Cluster cluster;
  {
    auto s = pg_server(cluster.url());
    const std::string before = test::submit(s.http(), test::quick_spec("fig4a", 2));
    CHECK(test::wait_job(s.http(), before, test::is_finished)["status"] == "succeeded");

    cluster.stop();
    auto refused = test::post_json(s.http(), "/api/v1/jobs", test::quick_spec("fig4a", 2));
    CHECK(refused->status == 503);
    CHECK(refused->get_header_value("Retry-After") != "");
    CHECK(test::body_of(refused)["type"] == "urn:otoc:problem:store-unavailable");
    auto r = s.http().Get(("/api/v1/jobs/" + before + "/result").c_str());
    REQUIRE(r);
    CHECK(r->status == 503);
    CHECK(r->get_header_value("Retry-After") != "");
    CHECK(s.http().Get("/api/v1/health")->status == 503);

    cluster.start();
    // The server reconnects without a restart of its own.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    int status = 0;
    std::string after;
    while (std::chrono::steady_clock::now() < deadline) {
      auto res = test::post_json(s.http(), "/api/v1/jobs", test::quick_spec("fig4a", 2));
      status = res->status;
      if (status == 202) {
        after = test::body_of(res)["id"];
        break;
      }
      CHECK(status == 503);
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    REQUIRE(status == 202);
    CHECK(test::wait_job(s.http(), after, test::is_finished)["status"] == "succeeded");
    r = s.http().Get(("/api/v1/jobs/" + before + "/result").c_str());
    REQUIRE(r);
    CHECK(r->status == 200);
    CHECK(s.http().Get("/api/v1/health")->status == 200);
  }

  test::TempDir root;
  std::vector<std::string> ids;
  {
    auto s = pg_server(cluster.url(), &root.path);
    for (int i = 0; i < 6; ++i) ids.push_back(test::submit(s.http(), test::quick_spec("fig4a", 4)));
    cluster.restart();  // pg_ctl restart -m fast: every connection is cut
    for (int i = 0; i < 3; ++i) {
      // Acknowledged after the restart: retried until it is committed.
      auto res = test::post_json(s.http(), "/api/v1/jobs", test::quick_spec("fig4a", 4));
      if (res->status == 202) ids.push_back(test::body_of(res)["id"]);
    }
    for (const auto& id : ids)
      CHECK(test::wait_job(s.http(), id, test::is_finished)["status"] == "succeeded");
  }
  // Every one of them is in the database as finished, with its result.
  for (const auto& id : ids) {
    CAPTURE(id);
    auto rows = test::pg::query(
        cluster.url(),
        "SELECT status, (result IS NOT NULL OR solution IS NOT NULL), attempts FROM jobs "
        "WHERE id = '" +
            id + "'");
    REQUIRE(rows.size() == 1);
    CHECK(rows[0][0] == "succeeded");
    CHECK(rows[0][1] == "t");
  }
}

// Two nodes on one database: the bound is the database's queue, whichever
// node the submissions came through.
TEST_CASE(
    "postgres: --queue-size bounds the database's queue across nodes: 503 queue-full with "
    "Retry-After, and room again once jobs leave it") {
  const std::string url = test::pg::fresh_database();
  auto node = [&](const std::string& id, int workers) {
    return test::TestServer([=](Config& c) {
      c.database_url = url;
      c.node_id = id;
      c.workers = workers;
      if (workers == 0) c.role = "api";
      c.express_work = 0;  // the quick jobs stay queued behind the long one
      c.queue_size = 3;
    });
  };
  auto a = node("a", 1);
  auto b = node("b", 0);
  const std::string running = test::submit(a.http(), test::long_spec());
  test::wait_job(a.http(), running, [](const json& j) { return j["status"] == "running"; });
  std::vector<std::string> queued = {test::submit(a.http(), test::quick_spec("fig4a", 1)),
                                     test::submit(b.http(), test::quick_spec("fig4a", 1)),
                                     test::submit(a.http(), test::quick_spec("fig4a", 1))};
  // Each node counts the database's queue at most every 100 ms.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  for (auto* s : {&a, &b}) {
    auto full = test::post_json(s->http(), "/api/v1/jobs", test::quick_spec("fig4a", 1));
    CHECK(full->status == 503);
    CHECK(full->get_header_value("Retry-After") != "");
    CHECK(full->get_header_value("Content-Type") == "application/problem+json");
    CHECK(test::body_of(full)["type"] == "urn:otoc:problem:queue-full");
    CHECK(test::body_of(full)["detail"] ==
          "the queue is full: 1 more job(s) would pass the 3 that may wait to run "
          "(--queue-size); retry later");
  }
  CHECK(test::pg::query(url, "SELECT count(*) FROM jobs")[0][0] == "4");
  auto metrics = b.http().Get("/api/v1/metrics");
  CHECK(metrics->body.find("otoc_jobs_rejected_total{reason=\"queue_full\"} 1") !=
        std::string::npos);

  a.http().Delete(("/api/v1/jobs/" + running).c_str());
  for (const auto& id : queued)
    CHECK(test::wait_job(b.http(), id, test::is_finished)["status"] == "succeeded");
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  CHECK(test::post_json(b.http(), "/api/v1/jobs", test::quick_spec("fig4a", 1))->status == 202);
}

// As the in-memory queue's express lane (test_jobs.cpp), on PostgreSQL.
TEST_CASE("postgres: a short job behind two long ones starts at once on the express worker") {
  const std::string url = test::pg::fresh_database();
  test::TestServer s([&](Config& c) {
    c.database_url = url;
    c.workers = 2;
  });
  auto a = test::submit(s.http(), test::long_spec());
  auto b = test::submit(s.http(), test::long_spec());
  auto c = test::submit(s.http(), test::long_spec());  // queued behind them: the lane skips it
  for (const auto& id : {a, b})
    test::wait_job(s.http(), id, [](const json& j) { return j["status"] == "running"; });
  const auto t0 = std::chrono::steady_clock::now();
  auto quick = test::submit(s.http(), test::quick_spec("fig4a", 2));
  json end = test::wait_job(s.http(), quick, test::is_finished, std::chrono::seconds(10));
  CHECK(end["status"] == "succeeded");
  CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5));
  CHECK(test::body_of(s.http().Get(("/api/v1/jobs/" + c).c_str()))["status"] == "queued");
  // The work estimate is stored with the job (what the express claim reads).
  CHECK(test::pg::query(url, "SELECT count(*) FROM jobs WHERE work > 0")[0][0] == "4");
  for (const auto& id : {a, b, c}) s.http().Delete(("/api/v1/jobs/" + id).c_str());
  for (const auto& id : {a, b}) test::wait_job(s.http(), id, test::is_finished);
}
