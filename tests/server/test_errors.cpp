// Every error class answers with its status and an RFC 9457 problem body,
// and none of them disturbs the server.
#include <doctest/doctest.h>

#include "support.hpp"

using namespace test;

namespace {

void check_problem(const httplib::Result& res, int status) {
  REQUIRE(res);
  CAPTURE(res->body);
  CHECK(res->status == status);
  CHECK(res->get_header_value("Content-Type") == "application/problem+json");
  json p = json::parse(res->body);
  CHECK(p["status"] == status);
  CHECK(p["type"].is_string());
  CHECK(p["title"].is_string());
  CHECK(p["detail"].is_string());
}

void check_alive(httplib::Client& c) {
  auto h = c.Get("/api/v1/health");
  REQUIRE(h);
  CHECK(h->status == 200);
}

}  // namespace

TEST_CASE("errors: malformed JSON, size, content type, route, id, method") {
  TestServer s;
  auto& c = s.http();
  check_problem(c.Post("/api/v1/jobs", "{\"problem\": ", "application/json"), 400);
  check_problem(c.Post("/api/v1/jobs", "", "application/json"), 400);
  check_problem(c.Post("/api/v1/jobs", std::string(100000, '['), "application/json"), 400);
  check_problem(c.Post("/api/v1/jobs", std::string((1 << 20) + 10, ' '), "application/json"), 413);
  check_problem(c.Post("/api/v1/jobs", "{}", "text/plain"), 415);
  {
    // A chunked body would slip past the size limit; it is refused unread.
    httplib::Client raw("127.0.0.1", s.port());
    auto chunked = raw.Post("/api/v1/jobs", {{"Transfer-Encoding", "chunked"}},
                            "1\r\n{\r\n0\r\n\r\n", "application/json");
    REQUIRE_MESSAGE(chunked,
                    "no answer to a chunked POST: " << httplib::to_string(chunked.error()));
    check_problem(chunked, 411);
  }
  check_problem(c.Post("/api/v1/simulate", "{}", "application/x-www-form-urlencoded"), 415);
  check_problem(c.Get("/api/v1/nothing-here"), 404);
  check_problem(c.Get("/no-such-file.html"), 404);
  check_problem(c.Get("/api/v1/jobs/01ARZ3NDEKTSV4RRFFQ69G5FAV"), 404);
  check_problem(c.Get("/api/v1/jobs/not-an-id"), 404);
  check_problem(c.Get("/api/v1/jobs/01ARZ3NDEKTSV4RRFFQ69G5FAV/result"), 404);
  check_problem(c.Delete("/api/v1/jobs/01ARZ3NDEKTSV4RRFFQ69G5FAV"), 404);
  check_problem(c.Get("/api/v1/presets/fig99"), 404);
  auto m = c.Delete("/api/v1/presets");
  check_problem(m, 405);
  CHECK(m->get_header_value("Allow") == "GET");
  check_alive(c);
}

TEST_CASE("errors: validation lists every bad field by JSON pointer") {
  TestServer s;
  json bad = {{"problem", "incentive"},
              {"game", {{"A0", {4.5, 4, 3}}, {"theta", -1}}},
              {"initial", {{"x", 1.5}, {"n", 0.3}}},
              {"colour", "blue"}};
  auto res = post_json(s.http(), "/api/v1/jobs", bad);
  check_problem(res, 422);
  json p = body_of(res);
  REQUIRE(p["errors"].is_array());
  std::set<std::string> pointers;
  for (const auto& e : p["errors"]) {
    CHECK(e["message"].is_string());
    pointers.insert(e["pointer"].get<std::string>());
  }
  CHECK(pointers.count("/game/A0"));
  CHECK(pointers.count("/game/theta"));
  CHECK(pointers.count("/initial/x"));
  CHECK(pointers.count("/colour"));

  auto preset = post_json(s.http(), "/api/v1/jobs", {{"preset", "fig99"}, {"extra", 1}});
  check_problem(preset, 422);
  CHECK(body_of(preset)["errors"].size() == 2);
  check_problem(post_json(s.http(), "/api/v1/jobs", {{"preset", "fig3-otoc"}}), 422);
  check_problem(post_json(s.http(), "/api/v1/jobs", json::array({1, 2})), 422);
  check_problem(post_json(s.http(), "/api/v1/simulate",
                          {{"model", "game"}, {"game", {{"A0", {7, 4, 3, 3}}}}, {"horizon", 1e5}}),
                422);
  check_problem(post_json(s.http(), "/api/v1/regime", {{"game", {{"A0", "nope"}}}}), 422);
  check_alive(s.http());
}

TEST_CASE("errors: a dt that gives more grid intervals than a number holds says so") {
  TestServer s;
  auto grid_message = [&](double dt) {
    auto res = post_json(s.http(), "/api/v1/jobs",
                         {{"preset", "fig4a"}, {"overrides", {{"solver", {{"dt", dt}}}}}});
    check_problem(res, 422);
    const json problem = body_of(res);
    for (const auto& e : problem["errors"])
      if (e["pointer"] == "/horizon") return e["message"].get<std::string>();
    FAIL("no error at /horizon: " << res->body);
    return std::string();
  };
  // 1e-300 gives about 1e302 intervals: past what a 64-bit integer holds.
  const std::string huge = grid_message(1e-300);
  CHECK(huge.find("gives over 10^18 grid intervals") != std::string::npos);
  CHECK(huge.find('-') == std::string::npos);
  // Within that range, the count itself: fig4a's horizon of 50 at 1e-6.
  CHECK(grid_message(1e-6).find("gives 50000000 grid intervals") != std::string::npos);
}

TEST_CASE("errors: the API token guards everything but health and static files") {
  TestServer s([](auto& c) { c.api_token = "s3cret-token"; });
  auto& c = s.http();
  auto none = c.Get("/api/v1/jobs");
  check_problem(none, 401);
  CHECK(none->get_header_value("WWW-Authenticate") == "Bearer");
  check_problem(c.Get("/api/v1/jobs", {{"Authorization", "Bearer s3cret-tokeX"}}), 401);
  check_problem(c.Get("/api/v1/jobs", {{"Authorization", "Bearer s3cret"}}), 401);
  check_problem(c.Get("/api/v1/jobs", {{"Authorization", "Basic czNjcmV0LXRva2Vu"}}), 401);
  check_problem(c.Post("/api/v1/jobs", quick_spec("fig4a", 1).dump(), "application/json"), 401);
  check_problem(c.Get("/api/v1/metrics"), 401);

  httplib::Headers auth{{"Authorization", "Bearer s3cret-token"}};
  CHECK(c.Get("/api/v1/jobs", auth)->status == 200);
  auto ok = c.Post("/api/v1/jobs", auth, quick_spec("fig4a", 1).dump(), "application/json");
  CHECK(ok->status == 202);
  CHECK(c.Get("/api/v1/health")->status == 200);
  CHECK(c.Get("/index.html")->status == 200);
  CHECK(c.Get("/")->status == 200);
}

TEST_CASE("errors: CORS headers only when an origin is configured") {
  {
    TestServer s;
    auto r = s.http().Get("/api/v1/health");
    CHECK_FALSE(r->has_header("Access-Control-Allow-Origin"));
  }
  TestServer s([](auto& c) { c.cors_origin = "http://localhost:5173"; });
  auto r = s.http().Get("/api/v1/health");
  CHECK(r->get_header_value("Access-Control-Allow-Origin") == "http://localhost:5173");
  auto pre = s.http().Options("/api/v1/jobs");
  REQUIRE(pre);
  CHECK(pre->status == 204);
  CHECK(pre->get_header_value("Access-Control-Allow-Headers").find("Authorization") !=
        std::string::npos);
}

TEST_CASE("errors: a flood of bad requests on many connections leaves the server answering") {
  TestServer s;
  std::vector<std::thread> threads;
  std::atomic<int> answered{0};
  for (int t = 0; t < 8; ++t)
    threads.emplace_back([&, t] {
      httplib::Client c("127.0.0.1", s.port());
      for (int i = 0; i < 25; ++i) {
        std::string body = t % 2 ? std::string(size_t(i) * 37, '{') : "[1,2,\"x\"";
        auto r = c.Post("/api/v1/jobs", body, "application/json");
        if (r && r->status >= 400 && r->status < 500) ++answered;
      }
    });
  for (auto& th : threads) th.join();
  CHECK(answered == 200);
  check_alive(s.http());
}
