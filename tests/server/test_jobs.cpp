// Jobs end to end: round trips against the core, progress over SSE, cancel,
// idempotency, the full queue, listing, and a graceful restart.
#include <doctest/doctest.h>

#include <unistd.h>

#include <atomic>
#include <set>
#include <sstream>
#include <thread>

#include "otoc/codec/codec.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/solver.hpp"
#include "support.hpp"

using namespace test;

namespace {

// What the core answers for the same request, solved here directly.
double core_J(const json& request) {
  const otoc::Preset* p = otoc::find_preset(request["preset"].get<std::string>());
  REQUIRE(p);
  json spec = p->spec;
  spec.merge_patch(request["overrides"]);
  return otoc::solve(otoc::codec::parse_problem(spec)).J;
}

struct SseEvent {
  std::string name, id;
  json data;
};

std::vector<SseEvent> parse_sse(const std::string& text) {
  std::vector<SseEvent> out;
  std::istringstream in(text);
  SseEvent cur;
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) {
      if (!cur.name.empty()) out.push_back(cur);
      cur = {};
    } else if (line.rfind("event: ", 0) == 0) {
      cur.name = line.substr(7);
    } else if (line.rfind("id: ", 0) == 0) {
      cur.id = line.substr(4);
    } else if (line.rfind("data: ", 0) == 0) {
      cur.data = json::parse(line.substr(6));
    }
  }
  return out;
}

std::vector<SseEvent> read_events(TestServer& s, const std::string& id) {
  httplib::Client c("127.0.0.1", s.port());
  c.set_read_timeout(20);
  std::string text;
  auto res = c.Get(("/api/v1/jobs/" + id + "/events").c_str(), [&](const char* d, size_t n) {
    text.append(d, n);
    return true;
  });
  REQUIRE(res);
  CHECK(res->status == 200);
  CHECK(res->get_header_value("Content-Type") == "text/event-stream");
  return parse_sse(text);
}

}  // namespace

TEST_CASE("jobs: a round trip per problem type gives the core's J") {
  TestServer s;
  for (std::string preset : {"fig2a", "fig4a", "fig5b"}) {
    CAPTURE(preset);
    json req = quick_spec(preset, 4);
    auto res = post_json(s.http(), "/api/v1/jobs", req);
    REQUIRE(res->status == 202);
    json st = body_of(res);
    CHECK(res->get_header_value("Location") == "/api/v1/jobs/" + st["id"].get<std::string>());
    CHECK(st["status"] == "queued");
    CHECK(st["created_at"].get<std::string>().back() == 'Z');
    std::string id = st["id"];

    json done = wait_job(s.http(), id, is_finished);
    REQUIRE(done["status"] == "succeeded");
    CHECK(done["progress"]["iterate"]["k"] == 4);
    CHECK(done["summary"]["solver_status"].is_string());
    CHECK(done["started_at"].is_string());
    CHECK(done["finished_at"].is_string());

    auto r = s.http().Get(("/api/v1/jobs/" + id + "/result").c_str());
    REQUIRE(r);
    REQUIRE(r->status == 200);
    json result = json::parse(r->body);
    double expected = core_J(req);
    CHECK(result["J"].get<double>() == doctest::Approx(expected).epsilon(1e-12));
    CHECK(done["summary"]["J"].get<double>() == doctest::Approx(expected).epsilon(1e-12));
    CHECK(result["history"].size() == 5);
    CHECK(result["trajectory"].contains("lambda"));

    // fields keeps what is asked (and J, theta, status); exclude drops dotted paths.
    json only = body_of(s.http().Get(("/api/v1/jobs/" + id + "/result?fields=trajectory").c_str()));
    CHECK(only.contains("trajectory"));
    CHECK(only.contains("J"));
    CHECK_FALSE(only.contains("history"));
    json slim = body_of(
        s.http().Get(("/api/v1/jobs/" + id + "/result?exclude=history,trajectory.lambda").c_str()));
    CHECK_FALSE(slim.contains("history"));
    CHECK_FALSE(slim["trajectory"].contains("lambda"));
    CHECK(slim["trajectory"].contains("x"));
  }
}

TEST_CASE("jobs: a plain spec body works as well as a preset reference") {
  TestServer s;
  json spec = otoc::find_preset("fig4a")->spec;
  spec["solver"]["iterations"] = 2;
  auto id = submit(s.http(), spec);
  json done = wait_job(s.http(), id, is_finished);
  CHECK(done["status"] == "succeeded");
  CHECK(done["problem"] == "propaganda");
}

TEST_CASE(
    "jobs: SSE streams every iteration and a final event and late clients get the state first") {
  TestServer s([](auto& c) {
    c.workers = 1;
    c.express_work = 0;  // no express lane: the quick job waits behind the long one
  });
  // Hold the only worker so the observed job is still queued when we connect.
  auto blocker = submit(s.http(), long_spec());
  wait_job(s.http(), blocker, [](const json& j) { return j["status"] == "running"; });
  auto id = submit(s.http(), quick_spec("fig4a", 6));

  std::vector<SseEvent> events;
  std::thread reader([&] { events = read_events(s, id); });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  CHECK(s.http().Delete(("/api/v1/jobs/" + blocker).c_str())->status == 202);
  reader.join();

  REQUIRE(events.size() >= 3);
  CHECK(events.front().name == "status");
  CHECK(events.front().data["status"] == "queued");
  CHECK(events.back().name == "done");
  CHECK(events.back().data["status"] == "succeeded");
  std::vector<int> ks;
  for (const auto& e : events)
    if (e.name == "iteration") {
      ks.push_back(e.data["k"].get<int>());
      CHECK(e.data.contains("J"));
      CHECK(e.data.contains("theta"));
      CHECK(e.data.contains("step"));
      CHECK(!e.data.contains("iterations"));
    }
  CHECK(ks == std::vector<int>{0, 1, 2, 3, 4, 5, 6});
  // u_0's states once, before k = 0: fig4a's grid (N = 5000) every third
  // point and T_f, the core's u_0 trajectory (a solve of no iterations).
  std::vector<std::size_t> states, first_iteration;
  for (std::size_t i = 0; i < events.size(); ++i) {
    if (events[i].name == "states") states.push_back(i);
    if (events[i].name == "iteration" && first_iteration.empty()) first_iteration.push_back(i);
  }
  REQUIRE(states.size() == 1);
  REQUIRE(first_iteration.size() == 1);
  CHECK(states[0] < first_iteration[0]);
  const json& preview = events[states[0]].data;
  json none = otoc::find_preset("fig4a")->spec;
  none.merge_patch(quick_spec("fig4a", 0)["overrides"]);
  const otoc::Trajectory u0 = otoc::solve(otoc::codec::parse_problem(none)).trajectory;
  REQUIRE(preview["t"].size() == 1668);
  for (std::size_t j = 0; j < preview["t"].size(); ++j) {
    const std::size_t i = std::min<std::size_t>(3 * j, u0.t.size() - 1);
    CHECK(preview["t"][j].get<double>() == u0.t[i]);
    CHECK(preview["x"][j].get<double>() == u0.x[i]);
    CHECK(preview["n"][j].get<double>() == u0.n[i]);
    CHECK(preview["o"][j].get<double>() == u0.o[i]);
  }

  // Connecting after the end: the current state, then the final event.
  auto late = read_events(s, id);
  REQUIRE(late.size() == 2);
  CHECK(late[0].name == "status");
  CHECK(late[0].data["status"] == "succeeded");
  CHECK(late[1].name == "done");

  CHECK(s.http().Get("/api/v1/jobs/01ARZ3NDEKTSV4RRFFQ69G5FAV/events")->status == 404);
}

TEST_CASE("jobs: a restart in logit resets progress for streams and pollers alike") {
  // The reproduction: in coordinates auto the plain attempt comes
  // within 1e-13 of a corner at k = 9 and the solve restarts in logit.
  const json spec = {{"problem", "incentive"},
                     {"game", {{"A0", {6, 4, 3, 3}}}},
                     {"initial", {{"x", 0.5}, {"n", 0.3}}},
                     {"horizon", 200},
                     {"solver", {{"iterations", 10}}}};
  TempDir dir;
  std::string id;
  {
    TestServer s(dir.path, [](auto& c) { c.workers = 1; });
    // Hold the only worker so the stream is open before the first iterate.
    auto blocker = submit(s.http(), long_spec());
    wait_job(s.http(), blocker, [](const json& j) { return j["status"] == "running"; });
    id = submit(s.http(), spec);

    std::vector<SseEvent> events;
    std::thread reader([&] { events = read_events(s, id); });
    // A poller meanwhile: (restarts, k) never goes back, because a restart
    // clears the iterate before the new attempt's k = 0 arrives.
    std::vector<std::pair<int, int>> polled;
    std::atomic<bool> polling{true};
    std::thread poller([&] {
      httplib::Client c("127.0.0.1", s.port());
      while (polling) {
        auto r = c.Get(("/api/v1/jobs/" + id).c_str());
        if (!r || r->status != 200) continue;
        const json p = json::parse(r->body)["progress"];
        polled.emplace_back(p["restarts"].get<int>(),
                            p["iterate"].is_null() ? -1 : p["iterate"]["k"].get<int>());
      }
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    CHECK(s.http().Delete(("/api/v1/jobs/" + blocker).c_str())->status == 202);
    reader.join();
    polling = false;
    poller.join();

    // The stream: k = 0.. of the plain attempt, one restart, then exactly
    // k = 0..10 in logit; SSE ids keep increasing throughout.
    std::vector<int> before, after;
    int restarts = 0;
    std::uint64_t last_id = 0;
    for (const auto& e : events) {
      if (e.name == "done") CHECK(e.id == "done");  // not a number of the ring
      if (!e.id.empty() && e.name != "done") {
        CHECK(std::stoull(e.id) >= last_id);
        if (e.name != "status" && e.name != "done") CHECK(std::stoull(e.id) > last_id);
        last_id = std::stoull(e.id);
      }
      if (e.name == "restart") {
        ++restarts;
        CHECK(e.data["coordinates"] == "logit");
        CHECK(e.data["reason"].get<std::string>().find("corner") != std::string::npos);
      }
      if (e.name == "iteration") (restarts ? after : before).push_back(e.data["k"].get<int>());
    }
    CHECK(restarts == 1);
    REQUIRE(before.size() >= 2);
    for (std::size_t k = 0; k < before.size(); ++k) CHECK(before[k] == int(k));
    CHECK(after == std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10});
    REQUIRE(events.back().name == "done");
    const json end = events.back().data;
    CHECK(end["status"] == "succeeded");
    CHECK(end["progress"]["iterations"] == 10);
    CHECK(end["progress"]["restarts"] == 1);
    CHECK(end["progress"]["iterate"]["k"] == 10);
    CHECK(end["summary"]["coordinates"] == "logit");
    CHECK(end["summary"]["iterations_done"] == 10);

    REQUIRE(!polled.empty());
    for (std::size_t i = 1; i < polled.size(); ++i)
      CHECK_MESSAGE(polled[i - 1] <= polled[i],
                    "(restarts, k) went from ("
                        << polled[i - 1].first << ", " << polled[i - 1].second << ") to ("
                        << polled[i].first << ", " << polled[i].second << ")");
    CHECK(body_of(s.http().Get(("/api/v1/jobs/" + id).c_str()))["progress"] == end["progress"]);
  }
  // After a server restart the finished job shows the same progress.
  TestServer s(dir.path, {});
  const json again = body_of(s.http().Get(("/api/v1/jobs/" + id).c_str()));
  CHECK(again["progress"]["restarts"] == 1);
  CHECK(again["progress"]["iterate"]["k"] == 10);
}

TEST_CASE(
    "jobs: cancel a queued job at once and a running one within an iteration and delete a finished "
    "one") {
  TestServer s([](auto& c) {
    c.workers = 1;
    c.express_work = 0;  // no express lane: the quick job waits behind the long one
  });
  auto running = submit(s.http(), long_spec());
  wait_job(s.http(), running, [](const json& j) {
    return j["status"] == "running" && j["progress"]["iterate"].is_object();
  });
  auto queued = submit(s.http(), quick_spec("fig4a", 2));

  auto r = s.http().Get(("/api/v1/jobs/" + running).c_str());
  CHECK(r->get_header_value("Retry-After") == "1");
  CHECK(s.http().Get(("/api/v1/jobs/" + running + "/result").c_str())->status == 409);

  auto q = s.http().Delete(("/api/v1/jobs/" + queued).c_str());
  REQUIRE(q->status == 200);
  CHECK(body_of(q)["status"] == "cancelled");
  CHECK(body_of(s.http().Get(("/api/v1/jobs/" + queued).c_str()))["status"] == "cancelled");

  auto d = s.http().Delete(("/api/v1/jobs/" + running).c_str());
  REQUIRE(d->status == 202);
  json at_cancel = body_of(d);
  CHECK(at_cancel["cancel_requested"] == true);
  json end = wait_job(s.http(), running, is_finished, std::chrono::seconds(15));
  CHECK(end["status"] == "cancelled");
  CHECK(end["summary"]["solver_status"] == "cancelled");
  // The solver polls before every iteration: the one in progress when the
  // cancel arrived (which may not have reported yet) is the last.
  CHECK(end["summary"]["iterations_done"].get<int>() <=
        at_cancel["progress"]["iterate"]["k"].get<int>() + 2);
  // The best control so far is kept.
  CHECK(s.http().Get(("/api/v1/jobs/" + running + "/result").c_str())->status == 200);

  CHECK(s.http().Delete(("/api/v1/jobs/" + running).c_str())->status == 204);
  CHECK(s.http().Get(("/api/v1/jobs/" + running).c_str())->status == 404);
  CHECK(s.http().Delete(("/api/v1/jobs/" + running).c_str())->status == 404);
}

TEST_CASE("jobs: Idempotency-Key returns the same job for the same body, 422 for another") {
  TestServer s;
  json body = quick_spec("fig4a", 2);
  httplib::Headers key{{"Idempotency-Key", "abc-123"}};
  auto a = post_json(s.http(), "/api/v1/jobs", body, key);
  auto b = post_json(s.http(), "/api/v1/jobs", body, key);
  REQUIRE(a->status == 202);
  REQUIRE(b->status == 202);
  CHECK(body_of(a)["id"] == body_of(b)["id"]);
  CHECK(b->get_header_value("Idempotent-Replayed") == "true");

  auto c = post_json(s.http(), "/api/v1/jobs", quick_spec("fig4a", 3), key);
  CHECK(c->status == 422);
  CHECK(c->get_header_value("Content-Type") == "application/problem+json");
  CHECK(body_of(c)["job_id"] == body_of(a)["id"]);

  // Without a key the same body is a new job.
  CHECK(submit(s.http(), body) != body_of(a)["id"].get<std::string>());
}

TEST_CASE("jobs: a full queue answers 503 with Retry-After and recovers") {
  TestServer s([](auto& c) {
    c.workers = 1;
    c.express_work = 0;  // the quick jobs stay queued behind the long one
    c.queue_size = 2;
  });
  auto running = submit(s.http(), long_spec());
  wait_job(s.http(), running, [](const json& j) { return j["status"] == "running"; });
  auto q1 = submit(s.http(), quick_spec("fig4a", 1));
  auto q2 = submit(s.http(), quick_spec("fig4a", 1));
  auto full = post_json(s.http(), "/api/v1/jobs", quick_spec("fig4a", 1));
  CHECK(full->status == 503);
  CHECK(full->get_header_value("Retry-After") != "");
  CHECK(full->get_header_value("Content-Type") == "application/problem+json");
  CHECK(body_of(full)["type"] == "urn:otoc:problem:queue-full");

  auto metrics = s.http().Get("/api/v1/metrics");
  CHECK(metrics->body.find("otoc_queue_depth 2") != std::string::npos);
  CHECK(metrics->body.find("otoc_jobs_running 1") != std::string::npos);
  CHECK(metrics->body.find("otoc_jobs_rejected_total{reason=\"queue_full\"} 1") !=
        std::string::npos);

  s.http().Delete(("/api/v1/jobs/" + running).c_str());
  wait_job(s.http(), q2, is_finished);
  CHECK(post_json(s.http(), "/api/v1/jobs", quick_spec("fig4a", 1))->status == 202);
}

TEST_CASE("jobs: listing is newest first, filters by status, and pages with a cursor") {
  TestServer s;
  std::vector<std::string> ids;
  for (int i = 0; i < 5; ++i) ids.push_back(submit(s.http(), quick_spec("fig4a", 1)));
  for (const auto& id : ids) wait_job(s.http(), id, is_finished);

  json page1 = body_of(s.http().Get("/api/v1/jobs?limit=2"));
  REQUIRE(page1["jobs"].size() == 2);
  CHECK(page1["jobs"][0]["id"] == ids[4]);
  CHECK(page1["jobs"][1]["id"] == ids[3]);
  std::string cursor = page1["next_cursor"];
  json page2 = body_of(s.http().Get(("/api/v1/jobs?limit=2&cursor=" + cursor).c_str()));
  CHECK(page2["jobs"][0]["id"] == ids[2]);
  CHECK(page2["jobs"][1]["id"] == ids[1]);
  json page3 = body_of(s.http().Get(
      ("/api/v1/jobs?limit=2&cursor=" + page2["next_cursor"].get<std::string>()).c_str()));
  CHECK(page3["jobs"].size() == 1);
  CHECK(page3["next_cursor"].is_null());

  CHECK(body_of(s.http().Get("/api/v1/jobs?status=succeeded"))["jobs"].size() == 5);
  CHECK(body_of(s.http().Get("/api/v1/jobs?status=queued,running"))["jobs"].empty());
  CHECK(s.http().Get("/api/v1/jobs?status=bogus")->status == 400);
  CHECK(s.http().Get("/api/v1/jobs?limit=0")->status == 400);
  CHECK(s.http().Get("/api/v1/jobs?cursor=nope")->status == 400);

  // ?include=spec: each job with its spec as solved, as GET /jobs/{id}/spec has it.
  json with = body_of(s.http().Get("/api/v1/jobs?limit=2&include=spec"));
  REQUIRE(with["jobs"].size() == 2);
  CHECK(with["jobs"][0]["spec"] ==
        body_of(s.http().Get(("/api/v1/jobs/" + ids[4] + "/spec").c_str())));
  CHECK_FALSE(page1["jobs"][0].contains("spec"));
  CHECK(s.http().Get("/api/v1/jobs?include=bogus")->status == 400);
}

TEST_CASE("jobs: retention keeps only the newest finished jobs") {
  TestServer s([](auto& c) { c.retention_count = 2; });
  std::vector<std::string> ids;
  for (int i = 0; i < 4; ++i) ids.push_back(submit(s.http(), quick_spec("fig4a", 1)));
  // Not wait_job: a job may finish and be pruned between two polls.
  auto code = [&](int i) {
    return s.http().Get(("/api/v1/jobs/" + ids[size_t(i)]).c_str())->status;
  };
  auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(15);
  while (!(code(0) == 404 && code(1) == 404) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  CHECK(code(0) == 404);
  CHECK(code(1) == 404);
  for (int i : {2, 3})
    CHECK(wait_job(s.http(), ids[size_t(i)], is_finished)["status"] == "succeeded");
}

TEST_CASE("jobs: shutdown leaves unfinished jobs queued and a restart runs them") {
  TempDir dir;
  std::string running, queued;
  {
    TestServer s(dir.path, [](auto& c) { c.workers = 1; });
    running = submit(s.http(), quick_spec("fig2a", 100000));  // long enough to be interrupted
    wait_job(s.http(), running, [](const json& j) { return j["status"] == "running"; });
    queued = submit(s.http(), quick_spec("fig4a", 2));
    s.stop(std::chrono::milliseconds(100));  // grace shorter than the solve
  }
  TestServer s(dir.path, [](auto& c) { c.workers = 2; });
  json q = wait_job(s.http(), queued, is_finished);
  CHECK(q["status"] == "succeeded");
  // The interrupted solve starts again from scratch: a second attempt.
  json r = wait_job(s.http(), running, is_finished);
  CHECK(r["status"] == "succeeded");
  CHECK(r["attempts"] == 2);
  s.http().Delete(("/api/v1/jobs/" + running).c_str());
}

TEST_CASE("jobs: a spec over --max-work is a 422 naming the fields and the limit") {
  TestServer s([](auto& c) { c.max_work = 1e6; });
  // fig4a: 50 / 0.01 = 5,000 intervals x 201 iterates = 1.005e6.
  auto r = post_json(s.http(), "/api/v1/jobs", quick_spec("fig4a", 200));
  CHECK(r->status == 422);
  CHECK(r->get_header_value("Content-Type") == "application/problem+json");
  std::set<std::string> pointers;
  const json problem = body_of(r);
  for (const auto& e : problem["errors"]) {
    pointers.insert(e["pointer"].get<std::string>());
    CHECK(e["message"].get<std::string>().find("5000 x 201 = 1005000") != std::string::npos);
    CHECK(e["message"].get<std::string>().find("limit of 1e+06") != std::string::npos);
    CHECK(e["message"].get<std::string>().find("--max-work") != std::string::npos);
  }
  CHECK(pointers == std::set<std::string>{"/solver/iterations", "/solver/dt"});
  CHECK(post_json(s.http(), "/api/v1/jobs", quick_spec("fig4a", 199))->status == 202);
}

TEST_CASE("jobs: --job-timeout fails a job with error type timeout and keeps its best control") {
  TestServer s([](auto& c) {
    c.workers = 1;
    c.job_timeout = 0.5;
  });
  // Iterations of 15,000 intervals (no poll inside a pass falls in them),
  // so the deadline always finds iterates to keep; at 10^6 intervals it may
  // fall inside u_0's own passes, and the job then fails with no result.
  json spec = long_spec();
  spec["overrides"]["horizon"] = 150;
  auto id = submit(s.http(), spec);
  json end = wait_job(s.http(), id, is_finished, std::chrono::seconds(15));
  CHECK(end["status"] == "failed");
  CHECK(end["error"]["type"] == "timeout");
  CHECK(end["error"]["detail"].get<std::string>().find("--job-timeout 0.5 s") != std::string::npos);
  REQUIRE(end.contains("summary"));
  // Stopped by the server's clock, which the result says: not a cancel.
  CHECK(end["summary"]["solver_status"] == "time_limit");
  const auto started = end["started_at"].get<std::string>();
  auto r = s.http().Get(("/api/v1/jobs/" + id + "/result").c_str());
  REQUIRE(r->status == 200);
  json result = json::parse(r->body);
  CHECK(result["J"] == end["summary"]["J"]);
  CHECK(result["status"] == "time_limit");
  CHECK(result["convergence"] == "undetermined");
  CHECK(result["convergence_reason"].get<std::string>().find("time limit") != std::string::npos);
  CHECK(result["history"].size() == end["summary"]["iterations_done"].get<std::size_t>() + 1);
}

// 10^6 grid intervals, the most validation admits, and a line search that
// refuses every trial (alpha and beta near 1): batches of four trial passes,
// each a second or more on a loaded machine.
// With 50 backtracks the search gave up after about 3.5 s on a lightly loaded
// machine, inside the timeout case's 4 s; 1,000 (the most validation admits)
// keep iteration 0 going for a minute or more.
json one_long_iteration_spec() {
  return {{"preset", "fig2a"},
          {"overrides",
           {{"horizon", 3000},
            {"solver",
             {{"iterations", 5},
              {"dt", 0.003},
              {"alpha", 0.999999},
              {"beta", 0.999},
              {"max_backtracks", 1000}}}}}};
}

TEST_CASE(
    "jobs: a cancel or the time limit inside one long iteration ends the job within seconds") {
  using Clock = std::chrono::steady_clock;
  SUBCASE("cancel") {
    TestServer s([](auto& c) { c.workers = 1; });
    auto id = submit(s.http(), one_long_iteration_spec());
    wait_job(s.http(), id, [](const json& j) { return j["status"] == "running"; });
    // Into iteration 0's line search (u_0's passes take a second or two).
    std::this_thread::sleep_for(std::chrono::seconds(3));
    const auto t0 = Clock::now();
    const double cpu0 = cpu_seconds(::getpid());
    REQUIRE(s.http().Delete(("/api/v1/jobs/" + id).c_str())->status == 202);
    json end = wait_job(s.http(), id, is_finished, std::chrono::seconds(120));
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    const double spent = cpu_seconds(::getpid()) - cpu0;
    MESSAGE("cancel to cancelled: " << seconds << " s, " << spent << " s of CPU");
    CHECK(end["status"] == "cancelled");
    // The solver stops within a poll (2^14 intervals); what remains is the
    // final control's gradient and trajectory and the store, about a second
    // of CPU whatever the load. Before the passes polled, a cancel waited
    // for the batch in progress as well (seconds more). The wall clock
    // bounds the code only where the scheduler runs it: the worker is at
    // nice 10, behind whatever else is runnable.
    CHECK_MESSAGE(spent < 3, "the job went on for " << spent << " s of CPU after its cancel");
    if (!oversubscribed()) CHECK_MESSAGE(seconds < 5, "cancelled only " << seconds << " s later");
    if (end.contains("summary")) {
      CHECK(end["summary"]["solver_status"] == "cancelled");
      CHECK(s.http().Get(("/api/v1/jobs/" + id + "/result?fields=J").c_str())->status == 200);
    }
  }
  SUBCASE("timeout") {
    TestServer s([](auto& c) {
      c.workers = 1;
      c.job_timeout = 4;
    });
    auto id = submit(s.http(), one_long_iteration_spec());
    wait_job(s.http(), id, [](const json& j) { return j["status"] == "running"; });
    const auto t0 = Clock::now();
    // The limit runs from the start, which came before this saw it running:
    // from here on the job is past it.
    std::this_thread::sleep_until(t0 + std::chrono::seconds(4));
    const double cpu0 = cpu_seconds(::getpid());
    json end = wait_job(s.http(), id, is_finished, std::chrono::seconds(120));
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    const double spent = cpu_seconds(::getpid()) - cpu0;
    MESSAGE("running to failed at --job-timeout 4: " << seconds << " s, " << spent
                                                     << " s of CPU past the limit");
    CHECK(end["status"] == "failed");
    CHECK(end["error"]["type"] == "timeout");
    CHECK_MESSAGE(spent < 3, "the job went on for " << spent << " s of CPU past its limit");
    if (!oversubscribed()) CHECK_MESSAGE(seconds < 4 + 5, "failed only " << seconds << " s later");
  }
}

TEST_CASE("jobs: a short job behind two long ones starts at once on the express worker") {
  TestServer s([](auto& c) { c.workers = 2; });
  auto a = submit(s.http(), long_spec());
  auto b = submit(s.http(), long_spec());
  auto c = submit(s.http(), long_spec());  // queued behind them: the express lane skips it
  for (const auto& id : {a, b})
    wait_job(s.http(), id, [](const json& j) { return j["status"] == "running"; });
  const auto t0 = std::chrono::steady_clock::now();
  auto quick = submit(s.http(), quick_spec("fig4a", 2));
  json end = wait_job(s.http(), quick, is_finished, std::chrono::seconds(10));
  CHECK(end["status"] == "succeeded");
  CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5));
  CHECK(body_of(s.http().Get(("/api/v1/jobs/" + c).c_str()))["status"] == "queued");
  for (const auto& id : {a, b, c}) s.http().Delete(("/api/v1/jobs/" + id).c_str());
  for (const auto& id : {a, b}) wait_job(s.http(), id, is_finished);
}

TEST_CASE(
    "jobs: a result streamed from its compact form has the bytes of the document built whole") {
  TestServer s;
  auto id = submit(s.http(), quick_spec("fig4a", 3));
  json end = wait_job(s.http(), id, is_finished);
  REQUIRE(end["status"] == "succeeded");
  const std::string path = "/api/v1/jobs/" + id + "/result";
  auto streamed = s.http().Get(path.c_str());
  REQUIRE(streamed->status == 200);
  CHECK(streamed->get_header_value("Content-Type") == "application/json");
  // ?exclude= of a member not there (a single start's result has no starts)
  // builds the document with codec::to_json and dumps it, as every result
  // was sent before it was stored compactly.
  auto built = s.http().Get((path + "?exclude=starts").c_str());
  REQUIRE(built->status == 200);
  CHECK(streamed->body == built->body);
  const json doc = json::parse(streamed->body);
  CHECK(doc["J"] == end["summary"]["J"]);
  CHECK(doc["trajectory"]["x"].size() == doc["trajectory"]["u"].size() + 1);

  // ?fields=J from the summary: J, theta and status, as the document has them.
  auto head = s.http().Get((path + "?fields=J").c_str());
  REQUIRE(head->status == 200);
  CHECK(json::parse(head->body) ==
        json{{"J", doc["J"]}, {"theta", doc["theta"]}, {"status", doc["status"]}});
  // Gzip, as before, on the stream too.
  httplib::Headers gz{{"Accept-Encoding", "gzip"}};
  auto zipped = s.http().Get(path.c_str(), gz);
  REQUIRE(zipped->status == 200);
  CHECK(zipped->body == streamed->body);  // httplib's client inflates it
}

TEST_CASE("jobs: after the end, Last-Event-ID replays what was missed, and done's id gets 204") {
  TestServer s;
  const std::string id = submit(s.http(), quick_spec("fig4a", 4));
  REQUIRE(wait_job(s.http(), id, is_finished)["status"] == "succeeded");
  const std::string path = "/api/v1/jobs/" + id + "/events";
  auto stream = [&](const std::string& last_id) {
    httplib::Client c("127.0.0.1", s.port());
    record_responses(c);
    c.set_read_timeout(20);
    std::string text;
    auto res = c.Get(path.c_str(), {{"Last-Event-ID", last_id}}, [&](const char* d, size_t n) {
      text.append(d, n);
      return true;
    });
    REQUIRE(res);
    return std::make_pair(res->status, parse_sse(text));
  };
  // Fresh: the state and done, each with its own id, done's "done".
  const auto [fresh_status, fresh] = stream("");
  CHECK(fresh_status == 200);
  REQUIRE(fresh.size() == 2);
  CHECK(fresh[0].name == "status");
  CHECK(fresh[1].name == "done");
  const std::uint64_t last = std::stoull(fresh[0].id);
  CHECK(fresh[1].id == "done");
  // Status 1, states 2, iterations k = 0..4: a reconnect after event 4 gets
  // 5..last, iterations k = 2..4 and nothing else, then done.
  REQUIRE(last == 7);
  const auto [mid_status, mid] = stream("4");
  CHECK(mid_status == 200);
  REQUIRE(mid.size() == 4);
  for (int i = 0; i < 3; ++i) {
    CHECK(mid[i].name == "iteration");
    CHECK(mid[i].id == std::to_string(5 + i));
    CHECK(mid[i].data["k"] == 2 + i);
  }
  CHECK(mid[3].name == "done");
  CHECK(mid[3].id == fresh[1].id);
  // Saw the last iteration but not done: done alone.
  const auto [before_done, only_done] = stream(std::to_string(last));
  REQUIRE(only_done.size() == 1);
  CHECK(only_done[0].name == "done");
  // Saw done: 204 No Content, so that an EventSource stops.
  CHECK(stream(fresh[1].id).first == 204);
  CHECK(stream(fresh[1].id).second.empty());
  // A number past this node's end (another node's, say) is not done's id:
  // the state and done, never a 204 that would hide done.
  const auto [past_status, past] = stream("999999");
  CHECK(past_status == 200);
  REQUIRE(past.size() == 2);
  CHECK(past[1].name == "done");
}
