// The synchronous routes, static files, metrics, and the OpenAPI document
// checked against what the server does.
#include <doctest/doctest.h>

#include <regex>

#include "otoc/codec/codec.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/solver.hpp"
#include "support.hpp"

using namespace test;

TEST_CASE("api: presets, simulate and regime") {
  TestServer s;
  json list = body_of(s.http().Get("/api/v1/presets"));
  REQUIRE(list["presets"].size() == otoc::presets().size());
  CHECK_FALSE(list["presets"][0].contains("spec"));
  json fig4a = body_of(s.http().Get("/api/v1/presets/fig4a"));
  CHECK(fig4a["kind"] == "solve");
  CHECK(fig4a["spec"]["problem"] == "propaganda");
  CHECK(fig4a["published_J"].get<double>() == doctest::Approx(8.629));
  // ?include=spec: every preset with the spec GET /presets/{name} gives, in one answer.
  json with = body_of(s.http().Get("/api/v1/presets?include=spec"));
  REQUIRE(with["presets"].size() == otoc::presets().size());
  for (const auto& p : with["presets"]) {
    CAPTURE(p["name"]);
    CHECK(p == body_of(s.http().Get(("/api/v1/presets/" + p["name"].get<std::string>()).c_str())));
  }
  CHECK(s.http().Get("/api/v1/presets?include=specs")->status == 400);

  json sim_spec = {{"model", "game"},
                   {"game", {{"A0", {7, 4, 3, 3}}, {"theta", 0.5}}},
                   {"initial", {{"x", 0.5}, {"n", 0.3}}},
                   {"horizon", 20},
                   {"dt", 0.01}};
  auto sim = post_json(s.http(), "/api/v1/simulate", sim_spec);
  REQUIRE(sim->status == 200);
  json out = body_of(sim);
  auto direct = otoc::codec::to_json(otoc::simulate(otoc::codec::parse_simulation(sim_spec)));
  CHECK(out["trajectory"]["x"].size() == 2001);
  CHECK(out["trajectory"]["x"] == direct["trajectory"]["x"]);
  CHECK(out["regime"]["label"] == "OTOC");

  auto by_preset = post_json(s.http(), "/api/v1/simulate",
                             {{"preset", "fig3-v2"}, {"overrides", {{"horizon", 10}}}});
  REQUIRE(by_preset->status == 200);
  CHECK(body_of(by_preset)["trajectory"]["t"].size() == 1001);

  auto reg =
      post_json(s.http(), "/api/v1/regime", {{"game", {{"A0", {7, 4, 3, 3}}, {"theta", 0.5}}}});
  REQUIRE(reg->status == 200);
  CHECK(body_of(reg)["label"] == "OTOC");
  CHECK(body_of(post_json(s.http(), "/api/v1/regime",
                          {{"game", {{"A0", {5, 2, 3, 3}}, {"theta", 0.5}}}}))["label"] == "TOC1");
}

TEST_CASE("api: the defaults the dashboard shows are the codec's, for every problem and model") {
  TestServer s;
  json d = body_of(s.http().Get("/api/v1/defaults"));
  CHECK(d == otoc::codec::defaults());
  REQUIRE(d["problems"].size() == 3);
  CHECK(d["problems"]["incentive"]["objective"]["C2"] == 0);
  CHECK(d["problems"]["awareness"]["objective"]["C2"] == 1);
  CHECK(d["problems"]["propaganda"]["horizon"] == 50);
  CHECK(d["problems"]["incentive"]["control"]["u_max"] == 1);
  CHECK_FALSE(d["problems"]["propaganda"].contains("control"));
  CHECK(d["simulations"]["opinion"]["initial"].contains("o"));
  // A spec built from a default and the required fields parses to that default.
  json spec = d["problems"]["awareness"];
  spec["game"]["A0"] = {4.5, 4, 3, 3};
  CHECK(otoc::codec::to_json(otoc::codec::parse_problem(spec)) == spec);
}

TEST_CASE("api: static files are served from the static dir and nothing outside it") {
  TestServer s;
  auto& c = s.http();
  auto index = c.Get("/");
  REQUIRE(index);
  CHECK(index->status == 200);
  CHECK(index->body.find("otoc") != std::string::npos);
  auto lib = c.Get("/node_modules/uplot/dist/uPlot.iife.min.js");
  REQUIRE(lib);
  CHECK(lib->status == 200);
  CHECK(lib->body == "var uPlot = 1;\n");
  for (const char* path : {"/../secret.txt", "/%2e%2e/secret.txt", "/node_modules/../../secret.txt",
                           "/..%2fsecret.txt"}) {
    CAPTURE(path);
    auto r = c.Get(path);
    REQUIRE(r);
    CHECK(r->status >= 400);
    CHECK(r->body.find("not for the web") == std::string::npos);
  }
}

TEST_CASE("api: health and metrics") {
  TestServer s;
  json h = body_of(s.http().Get("/api/v1/health"));
  CHECK(h["status"] == "ok");
  CHECK(h["store"] == "ok");
  auto id = submit(s.http(), quick_spec("fig4a", 1));
  wait_job(s.http(), id, is_finished);
  auto m = s.http().Get("/api/v1/metrics");
  REQUIRE(m->status == 200);
  CHECK(m->get_header_value("Content-Type").find("text/plain") == 0);
  for (const char* name :
       {"otoc_queue_depth 0", "otoc_jobs_running 0", "otoc_jobs_submitted_total 1",
        "otoc_jobs_finished_total{outcome=\"succeeded\"} 1",
        "otoc_solve_seconds_bucket{le=\"+Inf\"} 1", "otoc_solve_seconds_count 1",
        "# TYPE otoc_solve_seconds histogram"})
    CHECK_MESSAGE(m->body.find(name) != std::string::npos, name);
  // Which node answered, with the version health reports.
  CHECK(m->body.find("otoc_node_info{node=\"local\",role=\"all\",store=\"sqlite\",version=\"" +
                     h["version"].get<std::string>() + "\"} 1\n") != std::string::npos);
}

TEST_CASE("api: every operation in openapi.json answers with a status it documents") {
  TestServer s;
  auto doc_res = s.http().Get("/api/v1/openapi.json");
  REQUIRE(doc_res->status == 200);
  json doc = json::parse(doc_res->body);
  CHECK(doc["openapi"] == "3.1.0");
  // Paths are relative to the one server URL, the API prefix.
  REQUIRE(doc["servers"].size() == 1);
  const std::string prefix = doc["servers"][0]["url"];
  CHECK(prefix == "/api/v1");

  auto finished = submit(s.http(), quick_spec("fig4a", 1));
  wait_job(s.http(), finished, is_finished);
  const json sweep_doc = {{"base", quick_spec("fig4a", 1)},
                          {"axes", {{{"path", "/game/theta"}, {"values", {0.5}}}}}};
  auto sweep_res = post_json(s.http(), "/api/v1/sweeps", sweep_doc);
  REQUIRE(sweep_res->status == 202);
  const std::string sweep = body_of(sweep_res)["id"];
  for (int i = 0; i < 400; ++i) {
    if (body_of(s.http().Get(("/api/v1/sweeps/" + sweep).c_str()))["status"] == "succeeded") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  // A request body that succeeds for each POST route.
  std::map<std::string, json> bodies = {
      {"/jobs", quick_spec("fig4a", 1)},
      {"/sweeps", sweep_doc},
      {"/simulate", {{"preset", "fig3-otoc"}, {"overrides", {{"horizon", 5}}}}},
      {"/regime", {{"game", {{"A0", {4.5, 4, 3, 3}}}}}}};

  int operations = 0;
  // DELETE last: it removes the job the other routes look at.
  for (const char* method : {"get", "post", "delete"}) {
    for (const auto& [path, item] : doc["paths"].items()) {
      if (!item.contains(method)) continue;
      ++operations;
      const std::string& id = path.starts_with("/sweeps") ? sweep : finished;
      std::string url = prefix + std::regex_replace(path, std::regex("\\{id\\}"), id);
      url = std::regex_replace(url, std::regex("\\{index\\}"), "0");
      url = std::regex_replace(url, std::regex("\\{name\\}"), "fig4a");
      std::string m = method;
      auto r = m == "get" ? s.http().Get(url.c_str())
               : m == "delete"
                   ? s.http().Delete(url.c_str())
                   : s.http().Post(url.c_str(), bodies.at(path).dump(), "application/json");
      REQUIRE_MESSAGE(r, method << " " << url);
      CAPTURE(url);
      CAPTURE(method);
      CHECK(item[method]["responses"].contains(std::to_string(r->status)));
      CHECK(r->status < 400);
    }
  }
  CHECK(operations == 24);
}

TEST_CASE("api: a second server refuses a data directory or a port that is in use") {
  TestServer s;
  auto same_dir = test_config(s.root());
  CHECK_THROWS_WITH(otoc::server::App{same_dir}, doctest::Contains("in use"));

  TempDir other;
  auto same_port = test_config(other.path);
  same_port.port = s.port();
  otoc::server::App second(same_port);
  CHECK_THROWS(second.bind());
  CHECK(s.http().Get("/api/v1/health")->status == 200);
}

TEST_CASE("api: a job's spec as solved, and large bodies are never brotli") {
  TestServer s;
  const json spec = quick_spec("fig4a", 2);
  const std::string id = submit(s.http(), spec);
  const json solved = body_of(s.http().Get(("/api/v1/jobs/" + id + "/spec").c_str()));
  CHECK(solved["problem"] == "propaganda");
  CHECK(solved["solver"]["iterations"] == 2);
  CHECK(solved["solver"]["alpha"] == 0.5);  // defaults filled in
  CHECK(otoc::codec::to_json(otoc::codec::parse_problem(solved)) == solved);
  CHECK(s.http().Get("/api/v1/jobs/01ZZZZZZZZZZZZZZZZZZZZZZZZ/spec")->status == 404);

  // Browsers offer br; at httplib's quality it takes seconds per megabyte.
  s.http().set_decompress(false);
  auto big = post_json(s.http(), "/api/v1/simulate", {{"preset", "fig3-v2"}},
                       {{"Accept-Encoding", "gzip, deflate, br"}});
  REQUIRE(big->status == 200);
  CHECK(big->get_header_value("Content-Encoding") == "gzip");
  auto only_br =
      post_json(s.http(), "/api/v1/simulate", {{"preset", "fig3-v2"}}, {{"Accept-Encoding", "br"}});
  REQUIRE(only_br->status == 200);
  CHECK(only_br->get_header_value("Content-Encoding").empty());
}

TEST_CASE("api: one path per route: a trailing or doubled slash is 404, naming the route") {
  TestServer s;
  for (const char* path : {"/api/v1/jobs/", "/api/v1//jobs", "/api/v1/presets/fig4a/"}) {
    CAPTURE(path);
    auto res = s.http().Get(path);
    REQUIRE(res);
    CHECK(res->status == 404);
    CHECK(body_of(res)["detail"].get<std::string>().find("did you mean") != std::string::npos);
  }
  CHECK(s.http().Get("/api/v1/jobs")->status == 200);
}

TEST_CASE("api: GET /defaults lists what a spec has only with lbfgsb or with starts") {
  TestServer s;
  const json defaults = body_of(s.http().Get("/api/v1/defaults"));
  // As the server fills them in for a spec that leaves them out.
  const std::string lbfgsb = submit(
      s.http(),
      {{"preset", "fig4a"},
       {"overrides", {{"horizon", 1}, {"solver", {{"method", "lbfgsb"}, {"iterations", 1}}}}}});
  const std::string starts = submit(
      s.http(),
      {{"preset", "fig4a"},
       {"overrides",
        {{"horizon", 1},
         {"solver",
          {{"iterations", 1}, {"initial_guess", nullptr}, {"starts", {{{"type", "zero"}}}}}}}}});
  const json a = body_of(s.http().Get(("/api/v1/jobs/" + lbfgsb + "/spec").c_str()));
  const json b = body_of(s.http().Get(("/api/v1/jobs/" + starts + "/spec").c_str()));
  CHECK(defaults["solver"]["lbfgsb"] == a["solver"]["lbfgsb"]);
  CHECK(defaults["solver"]["threads"] == b["solver"]["threads"]);
  CHECK(defaults["solver"].size() == 2);
  // Not in a problem's defaults, which are a hill_climb spec without starts.
  CHECK_FALSE(defaults["problems"]["propaganda"]["solver"].contains("lbfgsb"));
}
