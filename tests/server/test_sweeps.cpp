// Sweeps through the service: the table equals the core's numbers for the
// same point specs, CSV and JSON agree, cancel and delete, validation
// pointers, and a job is not starved behind a running sweep.
#include <doctest/doctest.h>

#include <algorithm>
#include <ctime>
#include <iomanip>
#include <sstream>
#include <thread>

#include <unistd.h>

#include "otoc/codec/codec.hpp"
#include "otoc/codec/sweep.hpp"
#include "otoc/solver.hpp"
#include "support.hpp"

using namespace test;

namespace {

// 2 x 3 points of a fig4a-class sweep, two iterations each: quick.
json small_sweep() {
  return {{"base", {{"preset", "fig4a"}, {"overrides", {{"solver", {{"iterations", 2}}}}}}},
          {"axes",
           {{{"path", "/objective/C2"}, {"logspace", {0.01, 1, 2}}},
            {{"path", "/game/theta"}, {"linspace", {0.3, 0.9, 3}}}}}};
}

// Many short points (fig4a at 3 iterations): a sweep still running while a test acts on it.
json big_sweep(int count) {
  return {{"base", {{"preset", "fig4a"}, {"overrides", {{"solver", {{"iterations", 3}}}}}}},
          {"axes", {{{"path", "/game/theta"}, {"linspace", {0.3, 0.9, count}}}}}};
}

// Seconds since the epoch of an ISO 8601 UTC time with milliseconds, as the status body has.
double epoch_seconds(const std::string& iso) {
  std::tm tm{};
  std::istringstream in(iso);
  in >> std::get_time(&tm, "%Y-%m-%dT%H:%M:%S");
  REQUIRE_MESSAGE(!in.fail(), iso);
  double fraction = 0;
  if (in.peek() == '.') in >> fraction;
  return double(::timegm(&tm)) + fraction;
}

std::string submit_sweep(httplib::Client& c, const json& doc) {
  auto res = post_json(c, "/api/v1/sweeps", doc);
  REQUIRE(res->status == 202);
  auto body = body_of(res);
  CHECK(res->get_header_value("Location") == "/api/v1/sweeps/" + body["id"].get<std::string>());
  return body["id"].get<std::string>();
}

json wait_sweep(httplib::Client& c, const std::string& id,
                const std::function<bool(const json&)>& pred,
                std::chrono::seconds timeout = std::chrono::seconds(40)) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  json body;
  while (std::chrono::steady_clock::now() < deadline) {
    auto res = c.Get(("/api/v1/sweeps/" + id).c_str());
    REQUIRE(res);
    body = json::parse(res->body);
    if (pred(body)) return body;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  FAIL("sweep " << id << " timed out: " << body.dump());
  return body;
}

// One point of 10^6 intervals (fig4a's horizon of 50 at dt 5e-5) and a
// thousand iterations: minutes of solving, each pass a fraction of a second.
json huge_point_sweep() {
  return {
      {"base",
       {{"preset", "fig4a"}, {"overrides", {{"solver", {{"dt", 5e-5}, {"iterations", 1000}}}}}}},
      {"axes", {{{"path", "/game/theta"}, {"values", {0.5}}}}}};
}

bool settled(const json& s) {
  return s["counts"]["queued"] == 0 && s["counts"]["running"] == 0 && s["status"] != "running" &&
         s["status"] != "queued";
}

}  // namespace

TEST_CASE("sweeps: the table is the core's numbers for each point's spec, bit for bit") {
  TestServer server([](otoc::server::Config& c) { c.workers = 2; });
  const std::string id = submit_sweep(server.http(), small_sweep());
  auto st = wait_sweep(server.http(), id, settled);
  CHECK(st["status"] == "succeeded");
  CHECK(st["counts"]["succeeded"] == 6);
  auto res = server.http().Get(("/api/v1/sweeps/" + id + "/points").c_str());
  REQUIRE(res->status == 200);
  const json cols = json::parse(res->body)["columns"];
  REQUIRE(cols["index"].size() == 6);

  const otoc::codec::Sweep sweep = otoc::codec::parse_sweep(small_sweep());
  for (std::size_t i : {std::size_t{0}, std::size_t{4}, std::size_t{5}}) {
    CAPTURE(i);
    const auto spec = otoc::codec::parse_problem(sweep.point_spec(i));
    const auto r = otoc::solve(spec);
    const auto s = otoc::summarise(spec, r);
    CHECK(cols["index"][i] == i);
    CHECK(cols["/game/theta"][i] == sweep.point_spec(i)["game"]["theta"]);
    CHECK(cols["J"][i].get<double>() == s.J);
    CHECK(cols["theta"][i].get<double>() == s.theta);
    CHECK(cols["x_T"][i].get<double>() == s.x_T);
    CHECK(cols["n_T"][i].get<double>() == s.n_T);
    CHECK(cols["mean_abs_u"][i].get<double>() == s.mean_abs_u);
    // The point's full result, regenerated, is the same solve.
    auto full = server.http().Get(
        ("/api/v1/sweeps/" + id + "/points/" + std::to_string(i) + "/result").c_str());
    REQUIRE(full->status == 200);
    CHECK(json::parse(full->body)["J"].get<double>() == r.J);
    auto point = body_of(
        server.http().Get(("/api/v1/sweeps/" + id + "/points/" + std::to_string(i)).c_str()));
    CHECK(point["spec"] == sweep.point_spec(i));
    CHECK(point["summary"]["J"].get<double>() == s.J);
  }
}

TEST_CASE("sweeps: CSV and JSON tables agree, and ?columns= chooses") {
  TestServer server([](otoc::server::Config& c) { c.workers = 2; });
  const std::string id = submit_sweep(server.http(), small_sweep());
  wait_sweep(server.http(), id, settled);
  // In the server's column order: the CSV header's.
  const auto cols = nlohmann::ordered_json::parse(
      server.http().Get(("/api/v1/sweeps/" + id + "/points").c_str())->body)["columns"];
  auto csv = server.http().Get(("/api/v1/sweeps/" + id + "/points?format=csv").c_str());
  REQUIRE(csv->status == 200);
  CHECK(csv->get_header_value("Content-Type").starts_with("text/csv"));
  httplib::Headers accept = {{"Accept", "text/csv"}};
  CHECK(server.http().Get(("/api/v1/sweeps/" + id + "/points").c_str(), accept)->body == csv->body);
  std::istringstream in(csv->body);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  for (auto it = cols.begin(); it != cols.end(); ++it) names.push_back(it.key());
  std::size_t row = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    for (const auto& n : names) cells.push_back(otoc::codec::csv_cell(cols[n][row]));
    std::string expected = otoc::codec::csv_line(cells);
    if (!expected.empty() && expected.back() == '\n') expected.pop_back();
    if (!expected.empty() && expected.back() == '\r') expected.pop_back();
    if (!line.empty() && line.back() == '\r') line.pop_back();
    CHECK(line == expected);
    ++row;
  }
  CHECK(row == 6);
  auto some = json::parse(
      server.http().Get(("/api/v1/sweeps/" + id + "/points?columns=index,J").c_str())->body);
  CHECK(some["columns"].size() == 2);
  CHECK(some["columns"]["J"].dump() == cols["J"].dump());
  CHECK(server.http().Get(("/api/v1/sweeps/" + id + "/points?columns=nope").c_str())->status ==
        400);
}

TEST_CASE("sweeps: validation answers 422 with the codec's pointers") {
  TestServer server;
  json doc = small_sweep();
  doc["axes"][0] = {{"path", "/objective/C2"}, {"values", {1, -2}}};
  auto res = post_json(server.http(), "/api/v1/sweeps", doc);
  CHECK(res->status == 422);
  CHECK(body_of(res)["errors"][0]["pointer"] == "/axes/0/values/1");
  doc["axes"][0] = {{"path", "/objective/nope"}, {"values", {1}}};
  res = post_json(server.http(), "/api/v1/sweeps", doc);
  CHECK(res->status == 422);
  CHECK(body_of(res)["errors"][0]["pointer"] == "/axes/0/path");
}

TEST_CASE("sweeps: DELETE cancels the unfinished points and keeps the finished, and then deletes") {
  TestServer server([](otoc::server::Config& c) { c.workers = 1; });
  const std::string id = submit_sweep(server.http(), big_sweep(200));
  wait_sweep(server.http(), id, [](const json& s) { return s["counts"]["succeeded"] >= 1; });
  auto del = server.http().Delete(("/api/v1/sweeps/" + id).c_str());
  REQUIRE(del->status == 200);
  CHECK(body_of(del)["status"] == "cancelled");
  auto st = wait_sweep(server.http(), id, settled);
  CHECK(st["status"] == "cancelled");
  const int done = st["counts"]["succeeded"].get<int>();
  CHECK(done >= 1);
  CHECK(st["counts"]["cancelled"].get<int>() == 200 - done);
  const json cols =
      json::parse(server.http().Get(("/api/v1/sweeps/" + id + "/points").c_str())->body)["columns"];
  CHECK(cols["index"].size() == std::size_t(done));
  CHECK(server.http().Delete(("/api/v1/sweeps/" + id).c_str())->status == 204);
  CHECK(server.http().Get(("/api/v1/sweeps/" + id).c_str())->status == 404);
}

TEST_CASE("sweeps: DELETE stops a running point of 10^6 intervals within a second") {
  TestServer server([](otoc::server::Config& c) { c.workers = 1; });
  const std::string id = submit_sweep(server.http(), huge_point_sweep());
  wait_sweep(server.http(), id, [](const json& s) { return s["counts"]["running"] == 1; });
  // Past u_0's passes (about 0.5 s of CPU), into the line search: a stop
  // there used to run the passes over the final control before it returned.
  REQUIRE_MESSAGE(test::wait_cpu(::getpid(), 2.0, std::chrono::seconds(120)),
                  "the point's solve did not get 2 s of CPU within 120 s");
  const auto t0 = std::chrono::steady_clock::now();
  const double cpu0 = test::cpu_seconds(::getpid());
  auto del = server.http().Delete(("/api/v1/sweeps/" + id).c_str());
  REQUIRE(del->status == 200);
  const json st = wait_sweep(server.http(), id, settled, std::chrono::seconds(30));
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double spent = test::cpu_seconds(::getpid()) - cpu0;
  MESSAGE("the point stopped " << took << " s after DELETE, the process using " << spent
                               << " s of CPU meanwhile");
  // What it waits for: the solver's next poll (every 2^14 grid intervals
  // inside a pass, milliseconds), the chunk's write, and this loop's next
  // look (50 ms). A cancelled point skips the passes over its final control
  // (about a second at 10^6 intervals): nobody keeps its result. Without
  // the stop the point runs for minutes.
  // The work after the stop does not depend on the machine's load: those
  // passes alone are about a second of CPU.
  CHECK_MESSAGE(spent < 0.3, "the point went on working for " << spent << " s of CPU after DELETE");
  // The wall clock measures the code only where the scheduler can run it: a
  // worker (at nice 10) behind more runnable processes than cores waits for
  // its share.
  if (test::oversubscribed())
    CHECK_MESSAGE(took < 5.0, "the 10^6-interval point did not stop within 5 s of DELETE");
  else
    CHECK_MESSAGE(took < 1.0, "the 10^6-interval point did not stop within 1 s of DELETE");
  CHECK(st["status"] == "cancelled");
  CHECK(st["counts"]["cancelled"] == 1);
  CHECK(st["counts"]["succeeded"] == 0);
  // Its worker is free: a job runs at once.
  const std::string job = submit(server.http(), quick_spec("fig4a", 1));
  CHECK(wait_job(server.http(), job, is_finished, std::chrono::seconds(20))["status"] ==
        "succeeded");
}

TEST_CASE("sweeps: a job submitted while a sweep runs starts within about one point") {
  // No express lane: the one worker is the sweep's, and must take the job next.
  TestServer server([](otoc::server::Config& c) {
    c.workers = 1;
    c.express_work = 0;
  });
  json doc = big_sweep(40);
  doc["base"]["overrides"]["solver"]["iterations"] = 40;  // points long enough to tell apart
  const std::string sweep = submit_sweep(server.http(), doc);
  wait_sweep(server.http(), sweep, [](const json& s) { return s["counts"]["succeeded"] >= 1; });
  const std::string job = submit(server.http(), quick_spec("fig4a", 1));
  const json ran = wait_job(server.http(), job, is_finished, std::chrono::seconds(60));
  REQUIRE(ran["started_at"].is_string());
  const double waited = epoch_seconds(ran["started_at"].get<std::string>()) -
                        epoch_seconds(ran["created_at"].get<std::string>());
  // What a job may wait for is the point running when it came; the longest point so
  // far is that point's measure, on this machine under its present load.
  const json cols = body_of(server.http().Get(
      ("/api/v1/sweeps/" + sweep + "/points?columns=solve_ms").c_str()))["columns"];
  double longest = 0;
  for (const auto& ms : cols["solve_ms"]) longest = std::max(longest, ms.get<double>() / 1000);
  const auto st = body_of(server.http().Get(("/api/v1/sweeps/" + sweep).c_str()));
  MESSAGE("the job waited " << waited << " s to start; the longest point took " << longest << " s; "
                            << st["counts"]["queued"] << " points still queued");
  // Twice the longest point and half a second for the store's commits on two loaded
  // cores; behind the sweep's queue it would wait for some 30 points.
  CHECK_MESSAGE(waited < 2 * longest + 0.5, "the job waited behind more than one point");
  CHECK(st["counts"]["queued"].get<int>() > 20);
  server.http().Delete(("/api/v1/sweeps/" + sweep).c_str());
}

TEST_CASE("sweeps: the status carries each axis's spacing and values and the document") {
  TestServer server([](otoc::server::Config& c) { c.workers = 1; });
  const std::string id = submit_sweep(server.http(), small_sweep());
  auto st = wait_sweep(server.http(), id, settled);
  const otoc::codec::Sweep sweep = otoc::codec::parse_sweep(small_sweep());
  REQUIRE(st["axes"].size() == 2);
  CHECK(st["axes"][0]["spacing"] == "logspace");
  CHECK(st["axes"][1]["spacing"] == "linspace");
  CHECK(st["axes"][0]["values"] == json(sweep.axes[0].values));
  CHECK(st["axes"][1]["values"] == json(sweep.axes[1].values));
  CHECK(st["document"] == otoc::codec::to_json(sweep));
  // The list and the event stream stay small: no values, no document.
  auto list = body_of(server.http().Get("/api/v1/sweeps"));
  CHECK(list["sweeps"][0]["axes"][0]["spacing"] == "logspace");
  CHECK_FALSE(list["sweeps"][0]["axes"][0].contains("values"));
  CHECK_FALSE(list["sweeps"][0].contains("document"));
}

TEST_CASE("sweeps: GET /sweeps pages newest first with limit and next_cursor") {
  TestServer server([](otoc::server::Config& c) { c.workers = 1; });
  json doc = small_sweep();
  doc["axes"] = {{{"path", "/game/theta"}, {"values", {0.5}}}};
  std::vector<std::string> ids;
  for (int i = 0; i < 3; ++i) ids.push_back(submit_sweep(server.http(), doc));
  auto page = body_of(server.http().Get("/api/v1/sweeps?limit=2"));
  REQUIRE(page["sweeps"].size() == 2);
  CHECK(page["sweeps"][0]["id"] == ids[2]);
  CHECK(page["sweeps"][1]["id"] == ids[1]);
  REQUIRE(page["next_cursor"] == ids[1]);
  auto rest = body_of(server.http().Get(
      ("/api/v1/sweeps?limit=2&cursor=" + page["next_cursor"].get<std::string>()).c_str()));
  REQUIRE(rest["sweeps"].size() == 1);
  CHECK(rest["sweeps"][0]["id"] == ids[0]);
  CHECK(rest["next_cursor"].is_null());
  CHECK(server.http().Get("/api/v1/sweeps?cursor=nope")->status == 400);
  // Each names its base's preset (null for a spec) and problem.
  CHECK(page["sweeps"][0]["preset"] == "fig4a");
  CHECK(page["sweeps"][0]["problem"] == "propaganda");
  json plain = doc;
  plain["base"] = body_of(server.http().Get("/api/v1/presets/fig2a"))["spec"];
  const std::string spec_based = submit_sweep(server.http(), plain);
  json listed = body_of(server.http().Get("/api/v1/sweeps?limit=1"))["sweeps"][0];
  CHECK(listed["id"] == spec_based);
  CHECK(listed["preset"].is_null());
  CHECK(listed["problem"] == "incentive");
  CHECK(body_of(server.http().Get(("/api/v1/sweeps/" + spec_based).c_str()))["problem"] ==
        "incentive");
}

TEST_CASE("sweeps: Idempotency-Key returns the same sweep for the same body, 422 for another") {
  TestServer server([](otoc::server::Config& c) { c.workers = 1; });
  httplib::Headers key{{"Idempotency-Key", "sweep-1"}};
  auto a = post_json(server.http(), "/api/v1/sweeps", small_sweep(), key);
  auto b = post_json(server.http(), "/api/v1/sweeps", small_sweep(), key);
  REQUIRE(a->status == 202);
  REQUIRE(b->status == 202);
  CHECK(body_of(a)["id"] == body_of(b)["id"]);
  CHECK(b->get_header_value("Location") == a->get_header_value("Location"));
  CHECK(b->get_header_value("Idempotent-Replayed") == "true");
  CHECK_FALSE(a->has_header("Idempotent-Replayed"));
  json other = small_sweep();
  other["mode"] = "zip";
  other["axes"][1]["linspace"][2] = 2;
  auto c = post_json(server.http(), "/api/v1/sweeps", other, key);
  CHECK(c->status == 422);
  CHECK(c->get_header_value("Content-Type") == "application/problem+json");
  CHECK(body_of(c)["sweep_id"] == body_of(a)["id"]);  // as a job's key names its job
  // Without a key the same body is a new sweep.
  CHECK(submit_sweep(server.http(), small_sweep()) != body_of(a)["id"].get<std::string>());
}

TEST_CASE("sweeps: concurrent requests with one Idempotency-Key make one sweep, each told its id") {
  TestServer server([](otoc::server::Config& c) { c.workers = 1; });
  // Many rounds of eight at once: the race (both past the key check, the
  // second's insert refused by the store) ended in a 500.
  for (int round = 0; round < 10; ++round) {
    const std::string key = "race-" + std::to_string(round);
    std::vector<std::thread> threads;
    std::vector<int> status(8);
    std::vector<std::string> ids(8);
    for (int i = 0; i < 8; ++i)
      threads.emplace_back([&, i] {
        httplib::Client c("127.0.0.1", server.port());
        auto r = c.Post("/api/v1/sweeps", {{"Idempotency-Key", key}}, small_sweep().dump(),
                        "application/json");
        status[i] = r ? r->status : -1;
        if (r && r->status == 202) ids[i] = json::parse(r->body)["id"].get<std::string>();
      });
    for (auto& t : threads) t.join();
    CAPTURE(round);
    for (int i = 0; i < 8; ++i) {
      CHECK(status[i] == 202);
      CHECK(ids[i] == ids[0]);
    }
  }
  const json all = body_of(server.http().Get("/api/v1/sweeps?limit=100"));
  CHECK(all["sweeps"].size() == 10);
}

TEST_CASE("sweeps: the event stream sends progress at most every 250 ms, then done") {
  TestServer server([](otoc::server::Config& c) { c.workers = 1; });
  const std::string id = submit_sweep(server.http(), big_sweep(12));
  httplib::Client c("127.0.0.1", server.port());
  c.set_read_timeout(30);
  record_responses(c);
  struct Arrival {
    std::string name, id;
    json data;
    std::chrono::steady_clock::time_point at;
  };
  std::vector<Arrival> events;
  std::string buffer;
  const auto t_open = std::chrono::steady_clock::now();
  auto res = c.Get(("/api/v1/sweeps/" + id + "/events").c_str(), [&](const char* d, size_t n) {
    buffer.append(d, n);
    for (std::size_t end; (end = buffer.find("\n\n")) != std::string::npos;) {
      const std::string frame = buffer.substr(0, end);
      buffer.erase(0, end + 2);
      Arrival a{{}, {}, {}, std::chrono::steady_clock::now()};
      std::istringstream in(frame);
      for (std::string line; std::getline(in, line);) {
        if (line.rfind("event: ", 0) == 0) a.name = line.substr(7);
        if (line.rfind("id: ", 0) == 0) a.id = line.substr(4);
        if (line.rfind("data: ", 0) == 0) a.data = json::parse(line.substr(6));
      }
      if (!a.name.empty()) events.push_back(std::move(a));
    }
    return true;
  });
  REQUIRE(res);
  CHECK(res->status == 200);
  CHECK(res->get_header_value("Content-Type") == "text/event-stream");
  REQUIRE(events.size() >= 2);
  CHECK(events.back().name == "done");
  CHECK(events.back().data["status"] == "succeeded");
  CHECK(events.back().data["progress"]["done"] == 12);
  int last_done = -1;
  for (std::size_t i = 0; i + 1 < events.size(); ++i) {
    CAPTURE(i);
    CHECK(events[i].name == "progress");
    const int done = events[i].data["progress"]["done"].get<int>();
    CHECK(done >= last_done);  // never backwards
    last_done = done;
  }
  // At most one frame per 250 ms (the first at once): counted over the
  // stream's life rather than gap by gap, which a busy test process could
  // bunch up on arrival.
  const double life = std::chrono::duration<double>(events.back().at - t_open).count();
  CAPTURE(life);
  CHECK(double(events.size()) <= life / 0.25 + 2);

  // Every event has its own id: progress 1, 2, ..., done "done". A reconnect
  // that saw done gets 204 (an EventSource stops); one that did not gets done.
  for (std::size_t i = 0; i + 1 < events.size(); ++i) CHECK(events[i].id == std::to_string(i + 1));
  CHECK(events.back().id == "done");
  const std::string path = "/api/v1/sweeps/" + id + "/events";
  auto seen_done = c.Get(path.c_str(), {{"Last-Event-ID", "done"}});
  REQUIRE(seen_done);
  CHECK(seen_done->status == 204);
  CHECK(seen_done->body.empty());
  auto missed_done = c.Get(path.c_str(), {{"Last-Event-ID", "1"}});
  REQUIRE(missed_done);
  CHECK(missed_done->status == 200);
  CHECK(missed_done->body.find("event: done\nid: done\n") != std::string::npos);
}

TEST_CASE("sweeps: retention prunes finished sweeps with their points, as it does jobs") {
  TestServer server([](otoc::server::Config& c) {
    c.workers = 1;
    c.retention_count = 1;
  });
  json doc = small_sweep();
  doc["axes"] = {{{"path", "/game/theta"}, {"values", {0.5}}}};
  const std::string first = submit_sweep(server.http(), doc);
  wait_sweep(server.http(), first, settled);
  const std::string second = submit_sweep(server.http(), doc);
  wait_sweep(server.http(), second, settled);
  // The older one goes (the janitor is nudged when a sweep ends).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  int code = 200;
  while (std::chrono::steady_clock::now() < deadline &&
         (code = server.http().Get(("/api/v1/sweeps/" + first).c_str())->status) == 200)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  CHECK(code == 404);
  CHECK(server.http().Get(("/api/v1/sweeps/" + second).c_str())->status == 200);
  CHECK(server.http().Get(("/api/v1/sweeps/" + first + "/points").c_str())->status == 404);
}

TEST_CASE("sweeps: a point over --max-work is a 422 at its axis value") {
  TestServer server([](otoc::server::Config& c) { c.max_work = 1e6; });
  // fig4a: 5,000 intervals; 200 iterations are 1.005e6 of work.
  json doc = {{"base", {{"preset", "fig4a"}}},
              {"axes", {{{"path", "/solver/iterations"}, {"values", {10, 199, 200, 500}}}}}};
  auto res = post_json(server.http(), "/api/v1/sweeps", doc);
  CHECK(res->status == 422);
  std::vector<std::string> pointers;
  const json problem = body_of(res);
  for (const auto& e : problem["errors"]) {
    pointers.push_back(e["pointer"].get<std::string>());
    CHECK(e["message"].get<std::string>().find("--max-work") != std::string::npos);
  }
  CHECK(pointers == std::vector<std::string>{"/axes/0/values/2", "/axes/0/values/3"});
  // An axis that does not set the work: the point is named in the message.
  doc = {{"base", {{"preset", "fig4a"}, {"overrides", {{"solver", {{"iterations", 300}}}}}}},
         {"axes", {{{"path", "/game/theta"}, {"values", {0.5}}}}}};
  res = post_json(server.http(), "/api/v1/sweeps", doc);
  CHECK(res->status == 422);
  CHECK(body_of(res)["errors"][0]["pointer"] == "/axes");
  CHECK(body_of(res)["errors"][0]["message"].get<std::string>().find("/game/theta = 0.5") !=
        std::string::npos);
  doc["base"]["overrides"]["solver"]["iterations"] = 199;
  CHECK(post_json(server.http(), "/api/v1/sweeps", doc)->status == 202);
}

TEST_CASE("sweeps: a point past --job-timeout fails with a timeout error, and the sweep goes on") {
  TestServer server([](otoc::server::Config& c) {
    c.workers = 1;
    c.job_timeout = 0.5;
  });
  // Point 0 climbs for minutes (as tests' long_spec, on 15,000 intervals);
  // point 1 is quick.
  json doc = {
      {"base",
       {{"preset", "fig2a"}, {"overrides", {{"horizon", 150}, {"solver", {{"alpha", 1e-300}}}}}}},
      {"axes", {{{"path", "/solver/iterations"}, {"values", {30000, 2}}}}}};
  const std::string id = submit_sweep(server.http(), doc);
  auto st = wait_sweep(server.http(), id, settled, std::chrono::seconds(30));
  CHECK(st["counts"]["failed"] == 1);
  CHECK(st["counts"]["succeeded"] == 1);
  const json cols =
      json::parse(server.http().Get(("/api/v1/sweeps/" + id + "/points").c_str())->body)["columns"];
  CHECK(cols["status"][0] == "failed");
  const std::string error = cols["error"][0].get<std::string>();
  CHECK(error.rfind("timeout: ", 0) == 0);
  CHECK(error.find("--job-timeout 0.5 s") != std::string::npos);
  // The best control so far's summary, stopped by the server's clock.
  CHECK(cols["solver_status"][0] == "time_limit");
  CHECK(cols["J"][0].is_number());
  CHECK(cols["iterations_done"][0].get<int>() > 0);
  CHECK(cols["status"][1] == "succeeded");
  CHECK(cols["error"][1].is_null());
}
