// The run search of GET /jobs (problem, method, convergence, tag, q, ranges
// by JSON pointer, sort) over every stored job, and a job's name, notes and
// tags (PATCH /jobs/{id}). Each search is checked against the same jobs
// filtered here from the complete listing (?limit=1000&include=spec).
#include <doctest/doctest.h>

#include <algorithm>
#include <chrono>
#include <random>
#include <set>
#include <thread>

#include "job_query.hpp"
#include "support.hpp"

using namespace test;

namespace {

std::string encode(const std::string& s) {
  std::string out;
  for (unsigned char c : s) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == ',' || c == '~') {
      out += static_cast<char>(c);
    } else {
      char buf[4];
      std::snprintf(buf, sizeof buf, "%%%02X", c);
      out += buf;
    }
  }
  return out;
}

// Every page of GET /jobs?<query> (50 a page, following next_cursor), in order.
std::vector<json> all_pages(httplib::Client& c, const std::string& query) {
  std::vector<json> out;
  std::string cursor;
  for (int pages = 0; pages < 100; ++pages) {
    const std::string path =
        "/api/v1/jobs?limit=50&" + query + (cursor.empty() ? "" : "&cursor=" + encode(cursor));
    auto res = c.Get(path.c_str());
    REQUIRE_MESSAGE(res, "no answer to " << path);
    REQUIRE_MESSAGE(res->status == 200, path << ": " << res->body);
    json page = json::parse(res->body);
    for (auto& j : page["jobs"]) out.push_back(j);
    if (page["next_cursor"].is_null()) return out;
    cursor = page["next_cursor"];
  }
  FAIL("more than 100 pages for " << query);
  return out;
}

std::vector<std::string> ids(const std::vector<json>& jobs) {
  std::vector<std::string> out;
  for (const auto& j : jobs) out.push_back(j["id"]);
  return out;
}

json patch(httplib::Client& c, const std::string& id, const json& body, int status = 200) {
  auto res = c.Patch(("/api/v1/jobs/" + id).c_str(), body.dump(), "application/json");
  REQUIRE(res);
  CHECK_MESSAGE(res->status == status, res->body);
  return json::parse(res->body);
}

}  // namespace

TEST_CASE("search: every match among 500 stored jobs, not only the newest 50, in any order") {
  TestServer s;
  // 500 short solves (dt = 0.1): θ in 50 values, every seventh by lbfgsb,
  // every third over T_f = 30 (hill_climb has not converged at K = 3 there).
  std::vector<std::string> submitted;
  for (int i = 0; i < 500; ++i) {
    json overrides = {{"horizon", i % 3 == 0 ? 30 : 10},
                      {"after_horizon", 0},
                      {"game", {{"theta", 0.2 + (i % 50) * 0.01}}},
                      {"solver", {{"iterations", 3}, {"dt", 0.1}}}};
    if (i % 7 == 0) overrides["solver"]["method"] = "lbfgsb";
    submitted.push_back(submit(s.http(), {{"preset", "fig4a"}, {"overrides", overrides}}));
  }
  for (auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(40);;) {
    auto left = body_of(s.http().Get("/api/v1/jobs?status=queued,running&limit=1"));
    if (left["jobs"].empty()) break;
    REQUIRE_MESSAGE(std::chrono::steady_clock::now() < deadline,
                    "500 short jobs still queued or running after 40 s");
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const json every = body_of(s.http().Get("/api/v1/jobs?limit=1000&include=spec"))["jobs"];
  REQUIRE(every.size() == 500);

  // The truth: the complete listing, filtered here.
  auto expect = [&](auto pred) {
    std::vector<std::string> out;
    for (const auto& j : every)
      if (pred(j)) out.push_back(j["id"]);
    return out;
  };
  auto timed = [&](const std::string& query) {
    const auto t0 = std::chrono::steady_clock::now();
    auto got = all_pages(s.http(), query);
    MESSAGE(
        query
        << ": " << got.size() << " jobs in "
        << std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()
        << " ms, every page");
    return got;
  };
  auto method = [](const json& j) { return j["spec"]["solver"]["method"].get<std::string>(); };
  auto verdict = [](const json& j) {
    return j.contains("summary") ? j["summary"]["convergence"].get<std::string>() : "";
  };
  auto theta = [](const json& j) { return j["spec"]["game"]["theta"].get<double>(); };

  const auto lbfgsb = expect([&](const json& j) { return method(j) == "lbfgsb"; });
  REQUIRE(lbfgsb.size() == 72);
  CHECK(ids(timed("method=lbfgsb")) == lbfgsb);
  const auto unconverged = expect([&](const json& j) { return verdict(j) == "not_converged"; });
  REQUIRE(unconverged.size() > 50);  // more than one page's worth
  CHECK(ids(timed("convergence=not_converged")) == unconverged);
  const auto band = expect([&](const json& j) { return theta(j) >= 0.3 && theta(j) <= 0.4; });
  REQUIRE(band.size() > 50);
  CHECK(ids(timed("range=" + encode("/game/theta:0.3:0.4"))) == band);
  CHECK(ids(timed("range=" + encode("/game/theta:0.3:0.4") + "&method=hill_climb&q=CONVERGED")) ==
        expect([&](const json& j) {
          return theta(j) >= 0.3 && theta(j) <= 0.4 && method(j) == "hill_climb" &&
                 !verdict(j).empty();
        }));
  // "not converged" as the dashboard writes it; a preset's name; open ends.
  CHECK(ids(timed("q=not%20converged")) == unconverged);
  CHECK(ids(timed("q=fig4a")).size() == 500);
  std::vector<double> Js;
  for (const auto& j : every) Js.push_back(j["summary"]["J"]);
  std::sort(Js.begin(), Js.end());
  char below[32];
  std::snprintf(below, sizeof below, "%.17g", Js[300]);
  const auto low =
      expect([&](const json& j) { return j["summary"]["J"].get<double>() <= Js[300]; });
  REQUIRE(low.size() > 50);
  CHECK(ids(timed("range=" + encode(std::string("/summary/J::") + below))) == low);

  // Sorted by J over every job, across pages, each job once; equal keys newest first.
  for (std::string order : {"asc", "desc"}) {
    CAPTURE(order);
    auto sorted = timed("sort=" + encode("/summary/J") + "&order=" + order);
    REQUIRE(sorted.size() == 500);
    const auto order_ids = ids(sorted);
    CHECK(std::set<std::string>(order_ids.begin(), order_ids.end()).size() == 500);
    bool in_order = true;
    for (std::size_t i = 1; i < sorted.size(); ++i) {
      const double a = sorted[i - 1]["summary"]["J"], b = sorted[i]["summary"]["J"];
      in_order = in_order && (order == "asc" ? a <= b : a >= b) &&
                 (a != b || sorted[i - 1]["id"] > sorted[i]["id"]);
    }
    CHECK(in_order);
  }
  // The default order's cursor still pages a search: newest first.
  auto newest = timed("problem=propaganda");
  CHECK(ids(newest) == expect([](const json&) { return true; }));
  CHECK(timed("problem=incentive").empty());
}

TEST_CASE("search: a bad filter is a 400 naming the parameter") {
  TestServer s;
  auto status_of = [&](const std::string& q) {
    auto res = s.http().Get(("/api/v1/jobs?" + q).c_str());
    REQUIRE(res);
    return std::make_pair(res->status, res->body);
  };
  for (auto [query, names] : std::vector<std::pair<std::string, std::string>>{
           {"method=newton", "method"},
           {"convergence=maybe", "convergence"},
           {"problem=chess", "problem"},
           {"range=" + encode("/game/theta:0.5"), "range"},
           {"range=" + encode("/game/theta:a:1"), "range"},
           {"range=" + encode("/game/theta:1:0"), "range"},
           {"range=" + encode("/nowhere/x:0:1"), "range"},
           {"range=" + encode("game/theta:0:1"), "range"},
           {"sort=J", "sort"},
           {"order=asc", "order"},
           {"sort=" + encode("/summary/J") + "&order=up", "order"},
           {"sort=" + encode("/summary/J") + "&cursor=nope", "cursor"}}) {
    CAPTURE(query);
    auto [status, body] = status_of(query);
    CHECK(status == 400);
    CHECK(json::parse(body)["detail"].get<std::string>().find(names) != std::string::npos);
  }
}

TEST_CASE("search: a job's name, notes and tags are patched, shown, searched and kept") {
  TempDir dir;
  std::string id, other;
  {
    TestServer s(dir.path, {});
    id = submit(s.http(), quick_spec("fig4a", 2));
    other = submit(s.http(), quick_spec("fig4a", 2));
    wait_job(s.http(), id, is_finished);
    wait_job(s.http(), other, is_finished);
    json st = patch(s.http(), id, {{"name", "C2 baseline"}, {"tags", {"paper", "fig4", "paper"}}});
    CHECK(st["name"] == "C2 baseline");
    CHECK(st["tags"] == json({"paper", "fig4"}));  // each once, in the order given
    CHECK_FALSE(st.contains("notes"));
    // A merge patch: what it leaves out stays.
    st = patch(s.http(), id, {{"notes", "as in the paper's figure 4"}});
    CHECK(st["name"] == "C2 baseline");
    CHECK(st["notes"] == "as in the paper's figure 4");
    CHECK(body_of(s.http().Get(("/api/v1/jobs/" + id).c_str()))["tags"] == json({"paper", "fig4"}));
    CHECK(ids(all_pages(s.http(), "tag=paper")) == std::vector<std::string>{id});
    CHECK(ids(all_pages(s.http(), "tag=paper,fig4")) == std::vector<std::string>{id});
    CHECK(all_pages(s.http(), "tag=paper,fig5").empty());
    CHECK(ids(all_pages(s.http(), "q=baseline")) == std::vector<std::string>{id});
    CHECK(ids(all_pages(s.http(), "q=FIGURE%204")) == std::vector<std::string>{id});
    const auto listed = all_pages(s.http(), "q=");
    REQUIRE(ids(listed) == std::vector<std::string>{other, id});
    CHECK(listed[1]["name"] == "C2 baseline");
    CHECK_FALSE(listed[0].contains("name"));

    // Bad members: 422 naming each by its pointer; nothing changes.
    json bad = patch(s.http(), id, {{"name", 3}, {"tags", {"a,b", ""}}, {"colour", "red"}}, 422);
    std::set<std::string> pointers;
    for (const auto& e : bad["errors"]) pointers.insert(e["pointer"]);
    CHECK(pointers == std::set<std::string>{"/name", "/tags/0", "/tags/1", "/colour"});
    CHECK(patch(s.http(), id, json::array(), 422)["errors"][0]["pointer"] == "");
    CHECK(patch(s.http(), id, {{"name", std::string(201, 'x')}}, 422)["errors"][0]["pointer"] ==
          "/name");
    CHECK(body_of(s.http().Get(("/api/v1/jobs/" + id).c_str()))["name"] == "C2 baseline");
    auto missing =
        s.http().Patch("/api/v1/jobs/01ARZ3NDEKTSV4RRFFQ69G5FAV", "{}", "application/json");
    REQUIRE(missing);
    CHECK(missing->status == 404);
    auto text = s.http().Patch(("/api/v1/jobs/" + id).c_str(), "{}", "text/plain");
    REQUIRE(text);
    CHECK(text->status == 415);
  }
  // Kept across a restart; null clears a member.
  TestServer s(dir.path, {});
  json st = body_of(s.http().Get(("/api/v1/jobs/" + id).c_str()));
  CHECK(st["name"] == "C2 baseline");
  CHECK(st["notes"] == "as in the paper's figure 4");
  st = patch(s.http(), id, {{"name", nullptr}, {"tags", nullptr}});
  CHECK_FALSE(st.contains("name"));
  CHECK_FALSE(st.contains("tags"));
  CHECK(st["notes"] == "as in the paper's figure 4");
  CHECK(all_pages(s.http(), "tag=paper").empty());
}

TEST_CASE("search: an annotation written while the job runs outlives its end") {
  TestServer s;
  const std::string id = submit(s.http(), long_spec());
  wait_job(s.http(), id, [](const json& j) { return j["status"] == "running"; });
  json st = patch(s.http(), id, {{"name", "the long one"}, {"tags", {"slow"}}});
  CHECK(st["status"] == "running");
  CHECK(st["name"] == "the long one");
  // The status a poller sees (cached while the job runs here) shows it too.
  CHECK(body_of(s.http().Get(("/api/v1/jobs/" + id).c_str()))["name"] == "the long one");
  REQUIRE(s.http().Delete(("/api/v1/jobs/" + id).c_str()));
  st = wait_job(s.http(), id, is_finished);
  CHECK(st["status"] == "cancelled");
  CHECK(st["name"] == "the long one");
  CHECK(ids(all_pages(s.http(), "tag=slow")) == std::vector<std::string>{id});
}

TEST_CASE(
    "search: a sorted page of 2,000 matches holds at most twice a page of keys and ids, and "
    "pages through them as a full sort does, ties and keyless jobs included") {
  using otoc::server::Ranked;
  std::mt19937 rng(7);
  std::vector<Ranked> all;
  for (int i = 0; i < 2000; ++i) {
    char id[16];
    std::snprintf(id, sizeof id, "j%05d", i);
    const int k = int(rng() % 300);  // ties
    all.push_back({k < 20 ? std::nullopt : std::optional<double>(k * 0.5), id});
  }
  for (bool ascending : {true, false}) {
    CAPTURE(ascending);
    auto order = all;
    std::sort(order.begin(), order.end(), [&](const Ranked& a, const Ranked& b) {
      return otoc::server::before(a, b, ascending);
    });
    const std::size_t limit = 7;
    std::optional<Ranked> after;
    std::size_t pages = 0, seen = 0;
    for (;; ++pages) {
      otoc::server::SortedPage page(ascending, limit, after);
      std::size_t most = 0;
      for (const auto& r : all) {  // newest first, as the engine lists them
        page.offer(r);
        most = std::max(most, page.held());
      }
      CHECK(most <= 2 * (limit + 1));
      const auto got = page.take();
      REQUIRE(got.size() <= limit + 1);
      for (std::size_t i = 0; i < std::min(got.size(), limit); ++i) {
        REQUIRE(seen + i < order.size());
        CHECK(got[i].id == order[seen + i].id);
      }
      seen += std::min(got.size(), limit);
      if (got.size() <= limit) break;
      after = got[limit - 1];
    }
    CHECK(seen == all.size());
    CHECK(pages == (all.size() + limit - 1) / limit - 1);
  }
}
