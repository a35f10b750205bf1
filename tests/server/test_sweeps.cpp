// Sweeps through the service: the table equals the core's numbers for the
// same point specs, CSV and JSON agree, cancel and delete, validation
// pointers, and a job is not starved behind a running sweep.
#include <doctest/doctest.h>

#include <sstream>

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

// Many points, each a few hundred ms: a sweep that is reliably still running.
json big_sweep(int count) {
  return {{"base", {{"preset", "fig4a"}, {"overrides", {{"solver", {{"iterations", 3}}}}}}},
          {"axes", {{{"path", "/game/theta"}, {"linspace", {0.3, 0.9, count}}}}}};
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

TEST_CASE("sweeps: CSV and JSON tables agree; ?columns= chooses") {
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

TEST_CASE("sweeps: DELETE cancels the unfinished points and keeps the finished; then deletes") {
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

TEST_CASE("sweeps: a job submitted while a sweep runs starts within about one point") {
  TestServer server([](otoc::server::Config& c) { c.workers = 1; });
  const std::string sweep = submit_sweep(server.http(), big_sweep(200));
  wait_sweep(server.http(), sweep, [](const json& s) { return s["counts"]["succeeded"] >= 1; });
  const auto t0 = std::chrono::steady_clock::now();
  const std::string job = submit(server.http(), quick_spec("fig4a", 1));
  wait_job(server.http(), job, is_finished, std::chrono::seconds(20));
  const double waited =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  auto st = body_of(server.http().Get(("/api/v1/sweeps/" + sweep).c_str()));
  // The job ran while most of the sweep still waited: it jumped the queue.
  CHECK(st["counts"]["queued"].get<int>() > 150);
  MESSAGE("job done " << waited << " s after submission");
  server.http().Delete(("/api/v1/sweeps/" + sweep).c_str());
}
