// The server as a separate process: kill -9 in the middle of a solve loses no
// accepted job, and SIGTERM exits 0 leaving unfinished jobs queued.
#include <doctest/doctest.h>

#include <fstream>

#include "support.hpp"

using namespace test;

namespace {

// The server on the data directory root/data, logging to root/server.log.
class LocalServer : public ServerProcess {
 public:
  LocalServer(const std::filesystem::path& root, const std::vector<std::string>& extra)
      : ServerProcess(args(root, extra), root / "server.log") {}

 private:
  static std::vector<std::string> args(const std::filesystem::path& root,
                                       const std::vector<std::string>& extra) {
    std::vector<std::string> out = {"--port",       "0",
                                    "--data-dir",   (root / "data").string(),
                                    "--static-dir", (root / "static").string(),
                                    "--log-level",  "info"};
    out.insert(out.end(), extra.begin(), extra.end());
    return out;
  }
};

// About two seconds of solving each on the development machine.
json medium_spec(int i) {
  return {{"preset", "fig2a"},
          {"overrides", {{"horizon", 3000 + i}, {"solver", {{"iterations", 40}, {"dt", 0.1}}}}}};
}

}  // namespace

TEST_CASE("durability: kill -9 mid-solve, restart, every accepted job succeeds") {
  TempDir dir;
  test_config(dir.path);  // creates the static dir
  std::vector<std::string> ids;
  {
    LocalServer p(dir.path, {"--workers", "1"});
    httplib::Client c("127.0.0.1", p.port());
    for (int i = 0; i < 3; ++i) ids.push_back(submit(c, medium_spec(i)));
    wait_job(c, ids[0], [](const json& j) {
      return j["status"] == "running" && j["progress"]["iterate"].is_object() &&
             j["progress"]["iterate"]["k"].get<int>() >= 2;
    });
    p.kill9();
  }
  LocalServer p(dir.path, {"--workers", "2"});
  httplib::Client c("127.0.0.1", p.port());
  c.set_read_timeout(20);
  for (const auto& id : ids) {
    CAPTURE(id);
    json end = wait_job(c, id, is_finished, std::chrono::seconds(40));
    CHECK(end["status"] == "succeeded");
    auto r = c.Get(("/api/v1/jobs/" + id + "/result").c_str());
    REQUIRE(r);
    CHECK(r->status == 200);
    CHECK(json::parse(r->body)["J"].is_number());
  }
  // The one that was running when the process died was started twice.
  CHECK(body_of(c.Get(("/api/v1/jobs/" + ids[0]).c_str()))["attempts"] == 2);
  CHECK(p.terminate(std::chrono::seconds(10)) == 0);
}

TEST_CASE("durability: SIGTERM stops within the grace period, exits 0, keeps jobs queued") {
  TempDir dir;
  test_config(dir.path);
  std::string running, queued;
  {
    LocalServer p(dir.path, {"--workers", "1", "--express-work", "0", "--shutdown-grace", "0.3"});
    httplib::Client c("127.0.0.1", p.port());
    running = submit(c, long_spec());
    wait_job(c, running, [](const json& j) { return j["status"] == "running"; });
    queued = submit(c, quick_spec("fig4a", 2));
    auto t0 = std::chrono::steady_clock::now();
    CHECK(p.terminate(std::chrono::seconds(10)) == 0);
    // Grace (0.3 s), the iteration in progress, and at most 1 s for idle
    // keep-alive connections; far below the 30 s default grace.
    CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(6));
  }
  LocalServer p(dir.path, {"--workers", "1", "--express-work", "0"});
  httplib::Client c("127.0.0.1", p.port());
  // The interrupted job comes back first (FIFO), so it runs again; cancel it
  // and the queued one follows.
  wait_job(c, running, [](const json& j) { return j["status"] == "running"; });
  CHECK(body_of(c.Get(("/api/v1/jobs/" + running).c_str()))["attempts"] == 2);
  CHECK(body_of(c.Get(("/api/v1/jobs/" + queued).c_str()))["status"] == "queued");
  c.Delete(("/api/v1/jobs/" + running).c_str());
  CHECK(wait_job(c, queued, is_finished)["status"] == "succeeded");
}

TEST_CASE("durability: kill -9 mid-sweep, restart: the sweep completes with a clean run's table") {
  const json doc = {
      {"base", {{"preset", "fig4a"}, {"overrides", {{"solver", {{"iterations", 3}}}}}}},
      {"axes", {{{"path", "/game/theta"}, {"linspace", {0.3, 0.9, 12}}}}}};
  auto points = [](httplib::Client& c, const std::string& id) {
    auto r = c.Get(("/api/v1/sweeps/" + id + "/points").c_str());
    REQUIRE(r);
    return json::parse(r->body)["columns"];
  };
  auto wait = [](httplib::Client& c, const std::string& id, int done) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    json s;
    while (std::chrono::steady_clock::now() < deadline) {
      auto r = c.Get(("/api/v1/sweeps/" + id).c_str());
      REQUIRE(r);
      s = json::parse(r->body);
      if (s["progress"]["done"].get<int>() >= done) return s;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    FAIL("sweep timed out: " << s.dump());
    return s;
  };
  TempDir clean_dir, dir;
  test_config(clean_dir.path);
  test_config(dir.path);
  json clean;
  {
    LocalServer p(clean_dir.path, {"--workers", "2"});
    httplib::Client c("127.0.0.1", p.port());
    const auto id = body_of(post_json(c, "/api/v1/sweeps", doc))["id"].get<std::string>();
    wait(c, id, 12);
    clean = points(c, id);
  }
  std::string id;
  json before;
  {
    LocalServer p(dir.path, {"--workers", "1"});
    httplib::Client c("127.0.0.1", p.port());
    id = body_of(post_json(c, "/api/v1/sweeps", doc))["id"].get<std::string>();
    wait(c, id, 3);
    before = points(c, id);  // every point shown here must survive
    p.kill9();
  }
  LocalServer p(dir.path, {"--workers", "2"});
  httplib::Client c("127.0.0.1", p.port());
  auto st = wait(c, id, 12);
  CHECK(st["status"] == "succeeded");
  CHECK(st["counts"]["succeeded"] == 12);
  const json after = points(c, id);
  for (std::size_t k = 0; k < before["index"].size(); ++k) {
    const auto i = before["index"][k].get<std::size_t>();
    CHECK(after["J"][i] == before["J"][k]);
  }
  for (const char* col : {"index", "J", "theta", "x_T", "n_T", "/game/theta", "status"})
    CHECK(after[col] == clean[col]);
  CHECK(p.terminate(std::chrono::seconds(10)) == 0);
}

TEST_CASE(
    "durability: SIGTERM stops a running sweep point of 10^6 intervals, and restart resumes it") {
  // One point of 10^6 intervals and a thousand iterations: minutes of solving.
  const json doc = {
      {"base",
       {{"preset", "fig4a"}, {"overrides", {{"solver", {{"dt", 5e-5}, {"iterations", 1000}}}}}}},
      {"axes", {{{"path", "/game/theta"}, {"values", {0.5}}}}}};
  auto status = [](const ServerProcess& p, const std::string& id) {
    return body_of(p.client()->Get(("/api/v1/sweeps/" + id).c_str()));
  };
  auto wait_running = [&](const ServerProcess& p, const std::string& id) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    json s;
    while (std::chrono::steady_clock::now() < deadline) {
      s = status(p, id);
      if (s["counts"]["running"] == 1) return s;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    FAIL("the point did not start: " << s.dump());
    return s;
  };
  TempDir dir;
  test_config(dir.path);
  std::string id;
  {
    LocalServer p(dir.path, {"--workers", "1", "--shutdown-grace", "0"});
    id = body_of(post_json(*p.client(), "/api/v1/sweeps", doc))["id"].get<std::string>();
    wait_running(p, id);
    // Past u_0's passes (about 0.5 s of CPU), into the line search: a stop
    // there used to run the passes over the final control before it returned.
    REQUIRE_MESSAGE(test::wait_cpu(p.server_pid(), 2.0, std::chrono::seconds(120)),
                    "the point's solve did not get 2 s of CPU within 120 s");
    // No connection of ours is left open (the clients above are gone), so
    // the exit waits for the point only.
    const auto t0 = std::chrono::steady_clock::now();
    const double cpu0 = test::cpu_seconds(p.server_pid());
    double cpu = 0;
    CHECK(p.terminate(std::chrono::seconds(30), &cpu) == 0);
    const double took =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    MESSAGE("exited " << took << " s after SIGTERM with a 10^6-interval point running, using "
                      << cpu - cpu0 << " s of CPU meanwhile");
    // What the exit waits for: the solver's next poll (every 2^14 grid
    // intervals inside a pass, milliseconds), the point's chunk handed back
    // and the store closed. A preempted point skips the passes over its
    // final control (about a second at 10^6 intervals): it is solved again.
    // Without the stop it runs to its end (minutes) or to --job-timeout.
    // The work after SIGTERM does not depend on the machine's load: those
    // passes alone are about a second of CPU (NaN, and so no check, when the
    // server runs in a container).
    CHECK_MESSAGE(!(cpu - cpu0 >= 0.3),
                  "the server went on working for " << cpu - cpu0 << " s of CPU after SIGTERM");
    // The wall clock measures the code only where the scheduler can run it:
    // a worker (at nice 10) behind more runnable processes than cores waits.
    if (test::oversubscribed())
      CHECK_MESSAGE(took < 5.0,
                    "the server did not exit within 5 s of SIGTERM with a "
                    "10^6-interval point running");
    else
      CHECK_MESSAGE(took < 1.0,
                    "the server did not exit within 1 s of SIGTERM with a "
                    "10^6-interval point running");
  }
  LocalServer p(dir.path, {"--workers", "1"});
  const json again = wait_running(p, id);  // the point runs again, from its start
  CHECK(again["status"] == "running");
  CHECK(again["counts"]["succeeded"] == 0);
  CHECK(again["counts"]["failed"] == 0);
  auto table = p.client()->Get(("/api/v1/sweeps/" + id + "/points").c_str());
  REQUIRE(table);
  CHECK(json::parse(table->body)["columns"]["index"].empty());  // nothing stored for it
  CHECK(p.client()->Delete(("/api/v1/sweeps/" + id).c_str())->status == 200);
  CHECK(p.terminate(std::chrono::seconds(10)) == 0);
}

namespace {

std::string text_of(const std::filesystem::path& file) {
  std::ifstream in(file);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace

TEST_CASE("durability: a job running at each of --max-attempts kill -9s fails as lost") {
  // A job that takes the server down (as one over the machine's limits
  // would) is the poison: kill -9 stands in for its crash. Each start is
  // counted before the solve, and the log names the job before it runs.
  constexpr int kAttempts = 2;
  TempDir dir;
  test_config(dir.path);
  const std::vector<std::string> flags = {
      "--workers", "1", "--express-work", "0", "--max-attempts", std::to_string(kAttempts)};
  std::string id;
  for (int run = 1; run <= kAttempts; ++run) {
    LocalServer p(dir.path, flags);
    httplib::Client c("127.0.0.1", p.port());
    if (run == 1) id = submit(c, long_spec());
    CAPTURE(run);
    wait_job(
        c, id,
        [&](const json& j) {
          return j["status"] == "running" && j["attempts"] == run &&
                 j["progress"]["iterate"].is_object();
        },
        std::chrono::seconds(30));
    p.kill9();
    // What an operator reads after the crash: the job it was running.
    CHECK(text_of(dir.path / "server.log")
              .find("job " + id + " running (attempt " + std::to_string(run) + ")") !=
          std::string::npos);
  }
  LocalServer p(dir.path, flags);
  httplib::Client c("127.0.0.1", p.port());
  const json end = body_of(c.Get(("/api/v1/jobs/" + id).c_str()));
  CHECK(end["status"] == "failed");
  CHECK(end["error"]["type"] == "lost");
  CHECK(end["attempts"] == kAttempts);
  CHECK(end["error"]["detail"].get<std::string>().find("--max-attempts") != std::string::npos);
  CHECK(text_of(dir.path / "server.log").find("job " + id + " failed as lost") !=
        std::string::npos);
  // It is not run again, and the server goes on with other work.
  const std::string next = submit(c, quick_spec("fig4a", 2));
  CHECK(wait_job(c, next, is_finished)["status"] == "succeeded");
  CHECK(body_of(c.Get(("/api/v1/jobs/" + id).c_str()))["attempts"] == kAttempts);
  CHECK(p.terminate(std::chrono::seconds(10)) == 0);
}

TEST_CASE("durability: a sweep chunk running at each of --max-attempts kill -9s fails as lost") {
  constexpr int kAttempts = 2;
  const json doc = {{"base", long_spec()}, {"axes", {{{"path", "/horizon"}, {"values", {3000}}}}}};
  TempDir dir;
  test_config(dir.path);
  const std::vector<std::string> flags = {"--workers", "1", "--max-attempts",
                                          std::to_string(kAttempts)};
  auto status = [](httplib::Client& c, const std::string& id) {
    return body_of(c.Get(("/api/v1/sweeps/" + id).c_str()));
  };
  std::string id;
  for (int run = 1; run <= kAttempts; ++run) {
    LocalServer p(dir.path, flags);
    httplib::Client c("127.0.0.1", p.port());
    if (run == 1) id = body_of(post_json(c, "/api/v1/sweeps", doc))["id"].get<std::string>();
    CAPTURE(run);
    const std::string started =
        "sweep " + id + ": points 0-0 running (attempt " + std::to_string(run) + ")";
    // Waits for the point to be claimed, and then for its solve to be well
    // under way (a few of its 0.1 s iterations on a loaded machine).
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (status(c, id)["counts"]["running"] != 1 ||
           text_of(dir.path / "server.log").find(started) == std::string::npos) {
      REQUIRE_MESSAGE(std::chrono::steady_clock::now() < deadline,
                      "the point did not start: " << status(c, id).dump());
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    p.kill9();
  }
  LocalServer p(dir.path, flags);
  httplib::Client c("127.0.0.1", p.port());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  json s = status(c, id);
  while (s["status"] != "failed") {
    REQUIRE_MESSAGE(std::chrono::steady_clock::now() < deadline,
                    "the sweep did not end: " << s.dump());
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    s = status(c, id);
  }
  CHECK(s["counts"]["failed"] == 1);
  const json point = body_of(c.Get(("/api/v1/sweeps/" + id + "/points/0").c_str()));
  CHECK(point["status"] == "failed");
  CHECK(point["summary"]["error"].get<std::string>().starts_with("lost: "));
  CHECK(p.terminate(std::chrono::seconds(10)) == 0);
}
