// Admission by the resource model: a job's or a sweep's estimated work,
// memory and kept bytes against the server's budgets, refused before
// anything is queued or run, with the fields and the flag named; the
// points waiting to run bounded with a 503; a multi-start's threads capped
// at the worker's share; a process limit refused, not fatal.
#include <doctest/doctest.h>

#include <arpa/inet.h>
#include <dirent.h>
#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <set>
#include <string>

#include "otoc/codec/codec.hpp"
#include "otoc/codec/presets.hpp"
#include "run_solve.hpp"
#include "support.hpp"

using namespace test;
using nlohmann::json;

namespace {

std::set<std::string> pointers_of(const json& problem) {
  std::set<std::string> out;
  for (const auto& e : problem["errors"]) out.insert(e["pointer"].get<std::string>());
  return out;
}

bool every_message_has(const json& problem, const std::string& text) {
  for (const auto& e : problem["errors"])
    if (e["message"].get<std::string>().find(text) == std::string::npos) return false;
  return !problem["errors"].empty();
}

// 10^6 intervals of fig2a.
json million(json solver) {
  solver["dt"] = 1e-4;
  if (solver.contains("starts")) solver["initial_guess"] = nullptr;  // the preset has one
  return {{"preset", "fig2a"}, {"overrides", {{"solver", solver}}}};
}

int threads_now() {
  int n = 0;
  if (DIR* d = opendir("/proc/self/task")) {
    while (dirent* e = readdir(d)) n += e->d_name[0] != '.';
    closedir(d);
  }
  return n;
}

}  // namespace

TEST_CASE("budget: a job over --max-request-memory is a 422 naming its fields and the limit") {
  TestServer s;  // the defaults
  // L-BFGS-B's largest memory at 10^6 intervals: 2 x 100 vectors of 8 MB.
  auto r = post_json(s.http(), "/api/v1/jobs",
                     million({{"method", "lbfgsb"}, {"lbfgsb", {{"memory", 100}}}}));
  REQUIRE(r->status == 422);
  const json problem = body_of(r);
  CHECK(pointers_of(problem) ==
        std::set<std::string>{"/solver/dt", "/horizon", "/solver/lbfgsb/memory"});
  CHECK(every_message_has(problem, "--max-request-memory"));
  CHECK(every_message_has(problem, "limit of 900 MB"));
  // The documented sizes fit: 10^6 intervals with the defaults, either method.
  for (const json& solver :
       {json{{"iterations", 1}}, json{{"iterations", 1}, {"method", "lbfgsb"}}}) {
    auto ok = post_json(s.http(), "/api/v1/jobs", million(solver));
    CHECK_MESSAGE(ok->status == 202, ok->body);
    s.http().Delete(("/api/v1/jobs/" + body_of(ok)["id"].get<std::string>()).c_str());
  }
}

TEST_CASE("budget: a multi-start's work counts every start (--max-work)") {
  TestServer s;
  json starts = json::array();
  for (int i = 0; i < 1000; ++i) starts.push_back({{"type", "constant"}, {"value", 0.001 * i}});
  // 1,000 starts x 10^6 intervals x 41 iterates: 4.1e10 over the default 1e10.
  auto r = post_json(s.http(), "/api/v1/jobs", million({{"starts", starts}, {"threads", 256}}));
  REQUIRE(r->status == 422);
  const json problem = body_of(r);
  CHECK(pointers_of(problem).count("/solver/starts") == 1);
  CHECK_MESSAGE(every_message_has(problem, "x 41 x 1000 = 41000000000"), problem.dump());
  // 16 starts of a preset are a documented use and fit.
  json sixteen = json::array();
  for (int i = 0; i < 16; ++i) sixteen.push_back({{"type", "constant"}, {"value", 0.05 * i}});
  auto ok =
      post_json(s.http(), "/api/v1/jobs",
                {{"preset", "fig2a"},
                 {"overrides", {{"solver", {{"initial_guess", nullptr}, {"starts", sixteen}}}}}});
  CHECK_MESSAGE(ok->status == 202, ok->body);
  s.http().Delete(("/api/v1/jobs/" + body_of(ok)["id"].get<std::string>()).c_str());
}

TEST_CASE("budget: keep full over --max-keep-bytes is a 422 at /keep; summary is accepted") {
  TestServer s([](otoc::server::Config& c) { c.max_keep_bytes = 50e6; });
  // 40 points of 10^5 intervals: each result some 8 x 10^5 numbers, 20 MB written out.
  json doc = {
      {"base",
       {{"preset", "fig2a"}, {"overrides", {{"solver", {{"dt", 1e-3}, {"iterations", 1}}}}}}},
      {"axes", {{{"path", "/game/theta"}, {"linspace", {0.3, 0.9, 40}}}}},
      {"keep", "full"}};
  auto r = post_json(s.http(), "/api/v1/sweeps", doc);
  REQUIRE(r->status == 422);
  const json problem = body_of(r);
  CHECK(pointers_of(problem) == std::set<std::string>{"/keep"});
  CHECK(every_message_has(problem, "--max-keep-bytes"));
  CHECK(every_message_has(problem, "limit of 50 MB"));
  doc["keep"] = "summary";
  auto ok = post_json(s.http(), "/api/v1/sweeps", doc);
  CHECK_MESSAGE(ok->status == 202, ok->body);
  s.http().Delete(("/api/v1/sweeps/" + body_of(ok)["id"].get<std::string>()).c_str());
}

TEST_CASE("budget: a sweep point over --max-request-memory is a 422 at its axis value") {
  TestServer s;
  json doc = {
      {"base",
       {{"preset", "fig2a"},
        {"overrides", {{"solver", {{"method", "lbfgsb"}, {"lbfgsb", {{"memory", 100}}}}}}}}},
      {"axes", {{{"path", "/solver/dt"}, {"values", {0.01, 1e-4}}}}}};
  auto r = post_json(s.http(), "/api/v1/sweeps", doc);
  REQUIRE(r->status == 422);
  const json problem = body_of(r);
  CHECK(pointers_of(problem) == std::set<std::string>{"/axes/0/values/1"});
  CHECK(every_message_has(problem, "--max-request-memory"));
}

TEST_CASE("budget: points waiting past --max-queued-points are a 503 with Retry-After") {
  TestServer s([](otoc::server::Config& c) {
    c.max_queued_points = 150;
    c.workers = 1;
  });
  // Points that wait: the one worker is held by a long job.
  const std::string hold = submit(s.http(), long_spec());
  json doc = {{"base", {{"preset", "fig4a"}}},
              {"axes", {{{"path", "/game/theta"}, {"linspace", {0.3, 0.9, 100}}}}}};
  auto first = post_json(s.http(), "/api/v1/sweeps", doc);
  REQUIRE(first->status == 202);
  auto second = post_json(s.http(), "/api/v1/sweeps", doc);
  CHECK(second->status == 503);
  CHECK(second->has_header("Retry-After"));
  CHECK(body_of(second)["detail"].get<std::string>().find("--max-queued-points") !=
        std::string::npos);
  doc["axes"][0]["linspace"][2] = 50;  // within the bound still
  auto third = post_json(s.http(), "/api/v1/sweeps", doc);
  CHECK(third->status == 202);
  for (const json& r : {body_of(first), body_of(third)})
    s.http().Delete(("/api/v1/sweeps/" + r["id"].get<std::string>()).c_str());
  s.http().Delete(("/api/v1/jobs/" + hold).c_str());
}

TEST_CASE("budget: 1,200 axes of 100,000 values are a 422 at /axes") {
  TestServer s;
  json axes = json::array();
  for (int a = 0; a < 1200; ++a)
    axes.push_back({{"path", "/game/theta"}, {"linspace", {0.1, 1, 100000}}});
  auto r = post_json(s.http(), "/api/v1/sweeps", {{"base", {{"preset", "fig4a"}}}, {"axes", axes}});
  REQUIRE(r->status == 422);
  CHECK(pointers_of(body_of(r)) == std::set<std::string>{"/axes"});
}

TEST_CASE("budget: a job's multi-start runs on its worker's share of threads") {
  otoc::ProblemSpec spec = otoc::codec::parse_problem(otoc::find_preset("fig2a")->spec);
  spec.solver.iterations = 3;
  for (int i = 0; i < 6; ++i) {
    otoc::InitialGuess g;
    g.kind = otoc::GuessKind::constant;
    g.value = 0.1 * i;
    spec.solver.starts.push_back(g);
  }
  spec.solver.threads = 256;
  // The stop hook is polled from the threads running the starts.
  auto most_threads = [&](unsigned cap) {
    const int before = threads_now();
    int most = 0;
    otoc::server::RunHooks hooks;
    hooks.max_threads = cap;
    hooks.stop_requested = [&] {
      most = std::max(most, threads_now() - before);
      return otoc::server::StopRequest::none;
    };
    const auto outcome = otoc::server::run_solve(spec, hooks);
    REQUIRE(std::holds_alternative<otoc::server::JobEnd>(outcome));
    CHECK(std::get<otoc::server::JobEnd>(outcome).status == otoc::server::JobStatus::succeeded);
    return most;
  };
  CHECK(most_threads(1) == 0);  // the caller's thread alone
  CHECK(most_threads(2) == 1);
  CHECK(most_threads(0) == 5);  // uncapped: one thread per start, as the spec asks
}

TEST_CASE("budget: under a process limit of 150 the server refuses threads, never aborts") {
  if (const char* image = std::getenv("OTOC_TEST_IMAGE"); image && *image) {
    MESSAGE("a container's limit is docker's to set: not run against an image");
    return;
  }
  TempDir dir;
  std::filesystem::permissions(dir.path, std::filesystem::perms::all);
  // RLIMIT_NPROC counts the threads of the real user, and root is exempt:
  // the server runs as nobody, which runs nothing else here, limited to 150
  // as a container's pids limit would. A copy of the executable, because
  // nobody may not reach the build tree (a clone in a mode-700 directory).
  const auto executable = dir.path / "otoc-server";
  std::filesystem::copy_file(OTOC_SERVER_BIN, executable);
  ServerProcess p(
      {"--port", "0", "--data-dir", (dir.path / "data").string(), "--static-dir", dir.path.string(),
       "--log-level", "warn", "--workers", "1"},
      dir.path / "server.log",
      [] {
        if (::getuid() == 0 && (::setgid(65534) != 0 || ::setuid(65534) != 0)) ::_exit(120);
        const rlimit limit{150, 150};
        if (::setrlimit(RLIMIT_NPROC, &limit) != 0) ::_exit(121);
      },
      executable);
  // Connections that send nothing hold a thread each until the request
  // timeout: 200 of them ask for more threads than the limit leaves.
  std::vector<int> idle;
  for (int i = 0; i < 200; ++i) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<std::uint16_t>(p.port()));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0);
    idle.push_back(fd);
  }
  // A multi-start that asks for 256 threads, queued behind nothing.
  auto client = p.client();
  json starts = json::array();
  for (int i = 0; i < 16; ++i) starts.push_back({{"type", "constant"}, {"value", 0.05 * i}});
  std::this_thread::sleep_for(std::chrono::seconds(1));  // the pool has tried to grow
  for (int fd : idle) ::close(fd);
  // Alive: it answers (a thread is free again once the idle ones are closed).
  auto health = client->Get("/api/v1/health");
  REQUIRE(health);
  CHECK(health->status == 200);
  json spec = {
      {"preset", "fig2a"},
      {"overrides",
       {{"solver",
         {{"iterations", 3}, {"initial_guess", nullptr}, {"starts", starts}, {"threads", 256}}}}}};
  auto r = client->Post("/api/v1/jobs", spec.dump(), "application/json");
  REQUIRE(r);
  REQUIRE(r->status == 202);
  const std::string id = json::parse(r->body)["id"];
  json end;
  for (int i = 0; i < 300; ++i) {
    auto st = client->Get(("/api/v1/jobs/" + id).c_str());
    REQUIRE(st);
    end = json::parse(st->body);
    if (end["status"] != "queued" && end["status"] != "running") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  CHECK(end["status"] == "succeeded");
  CHECK(p.terminate(std::chrono::seconds(10)) == 0);
}

TEST_CASE("budget: keep full stores no more than admission's estimate, for every preset") {
  // --max-keep-bytes bounds what a sweep may store by this estimate, so it
  // must not be below what is stored: each preset's point, solved and kept
  // whole, against the codec's keep_bytes for it (and within a factor 2,
  // so that the bound does not refuse twice what it should).
  TestServer s;
  for (const auto& p : otoc::presets()) {
    if (p.kind != "solve") continue;
    const std::string& preset = p.name;
    CAPTURE(preset);
    const json doc = {
        {"base", {{"preset", preset}, {"overrides", {{"solver", {{"iterations", 3}}}}}}},
        {"axes", {{{"path", "/solver/iterations"}, {"values", {3}}}}},
        {"keep", "full"}};
    const double estimate = otoc::codec::parse_sweep(doc).cost.keep_bytes;
    const auto r = post_json(s.http(), "/api/v1/sweeps", doc);
    REQUIRE(r->status == 202);
    const std::string id = json::parse(r->body)["id"].get<std::string>();
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (body_of(s.http().Get(("/api/v1/sweeps/" + id).c_str()))["status"] != "succeeded") {
      REQUIRE(std::chrono::steady_clock::now() < deadline);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    auto stored = s.http().Get(("/api/v1/sweeps/" + id + "/points/0/result").c_str());
    REQUIRE(stored);
    REQUIRE(stored->status == 200);
    const double bytes = static_cast<double>(stored->body.size());
    MESSAGE(preset << ": stored " << bytes << " bytes, estimated " << estimate);
    CHECK(bytes <= estimate);
    CHECK(bytes >= estimate / 2);
  }
}
