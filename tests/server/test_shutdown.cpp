// SIGTERM with a 1 s grace, as a deployment sends it: the server exits 0
// within 5 s whatever its workers are doing (a job, a sweep point, both, a
// keep = full sweep just cancelled), on SQLite and on PostgreSQL. Each case
// runs OTOC_SHUTDOWN_ROUNDS times (default 1; the 20 of 20 is
// `OTOC_SHUTDOWN_ROUNDS=20 otoc_server_store_tests -tc='shutdown*'`).
#include <doctest/doctest.h>

#include <cstdlib>

#include "pg_support.hpp"
#include "support.hpp"

using namespace test;

namespace {

using Clock = std::chrono::steady_clock;

int rounds() {
  const char* v = std::getenv("OTOC_SHUTDOWN_ROUNDS");
  return v && std::atoi(v) > 0 ? std::atoi(v) : 1;
}

// A sweep of one point that runs for minutes (long_spec's), or of many short
// points keeping their whole results.
json long_sweep() {
  return {{"base", long_spec()}, {"axes", {{{"path", "/horizon"}, {"values", {3000}}}}}};
}
json full_sweep() {
  return {{"base", {{"preset", "fig4a"}, {"overrides", {{"solver", {{"iterations", 20}}}}}}},
          {"axes", {{{"path", "/game/theta"}, {"linspace", {0.3, 0.9, 400}}}}},
          {"keep", "full"}};
}

enum class Case { job, point, both, cancelled_full };
const char* name(Case c) {
  switch (c) {
    case Case::job: return "a running job";
    case Case::point: return "a running sweep point";
    case Case::both: return "a running job and sweep point";
    case Case::cancelled_full: return "a cancelled keep=full sweep";
  }
  return "";
}

void wait_for(const std::function<bool()>& pred, const std::string& what) {
  const auto deadline = Clock::now() + std::chrono::seconds(30);
  while (!pred()) {
    REQUIRE_MESSAGE(Clock::now() < deadline, "waited 30 s for " << what);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

// One round: the server on `store_args`, the case set up, then SIGTERM.
// Returns the exit status and the seconds from SIGTERM to exit.
std::pair<int, double> one_round(Case what, const std::vector<std::string>& store_args,
                                 const std::filesystem::path& root) {
  std::filesystem::create_directories(root / "static");
  std::vector<std::string> args = {
      "--port",           "0", "--static-dir",   (root / "static").string(),
      "--workers",        "2", "--express-work", "0",
      "--shutdown-grace", "1", "--log-level",    "info"};
  args.insert(args.end(), store_args.begin(), store_args.end());
  ServerProcess p(args, root / "server.log");
  {
    auto c = p.client();
    auto sweep_status = [&](const std::string& id) {
      return body_of(c->Get(("/api/v1/sweeps/" + id).c_str()));
    };
    if (what == Case::job || what == Case::both) {
      const std::string id = submit(*c, long_spec());
      wait_job(*c, id, [](const json& j) { return j["progress"]["iterate"].is_object(); });
    }
    if (what == Case::point || what == Case::both) {
      const auto id =
          body_of(post_json(*c, "/api/v1/sweeps", long_sweep()))["id"].get<std::string>();
      wait_for([&] { return sweep_status(id)["counts"]["running"] == 1; }, "the point to start");
    }
    if (what == Case::cancelled_full) {
      const auto id =
          body_of(post_json(*c, "/api/v1/sweeps", full_sweep()))["id"].get<std::string>();
      wait_for([&] { return sweep_status(id)["progress"]["done"].get<int>() >= 2; },
               "two points stored");
      auto r = c->Delete(("/api/v1/sweeps/" + id).c_str());
      REQUIRE(r);
      CHECK(r->status == 200);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));  // inside the solves
  }
  const auto t0 = Clock::now();
  const int status = p.terminate(std::chrono::seconds(30));
  const double took = std::chrono::duration<double>(Clock::now() - t0).count();
  return {status, took};
}

void matrix(const std::function<std::vector<std::string>(const std::filesystem::path&)>& store) {
  for (Case what : {Case::job, Case::point, Case::both, Case::cancelled_full}) {
    int ok = 0;
    double slowest = 0;
    for (int i = 0; i < rounds(); ++i) {
      TempDir dir;
      const std::string what_name = name(what);
      CAPTURE(what_name);
      CAPTURE(i);
      const auto [status, took] = one_round(what, store(dir.path), dir.path);
      // 1 s of grace, the solver's next poll and a stopped solve's last
      // pass, the store's last writes: the bound is 5 s.
      CHECK_MESSAGE(status == 0, "exit status " << status << " (-1: none within 30 s)");
      CHECK_MESSAGE(took < 5.0, "exited " << took << " s after SIGTERM");
      ok += status == 0 && took < 5.0;
      slowest = std::max(slowest, took);
    }
    MESSAGE(std::string(name(what)) << ": " << ok << " of " << rounds()
                                    << " exited 0 within 5 s (slowest " << slowest << " s)");
  }
}

}  // namespace

TEST_CASE("shutdown: SIGTERM with a 1 s grace exits 0 within 5 s, on SQLite") {
  matrix([](const std::filesystem::path& root) {
    return std::vector<std::string>{"--data-dir", (root / "data").string()};
  });
}

TEST_CASE("shutdown: SIGTERM with a 1 s grace exits 0 within 5 s, on PostgreSQL") {
  matrix([](const std::filesystem::path& root) {
    return std::vector<std::string>{"--data-dir", (root / "data").string(), "--database-url",
                                    pg::fresh_database()};
  });
}
