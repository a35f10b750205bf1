// The engine's contract (engine.hpp), run against both engines the server
// uses: the local one over SQLite and the PostgreSQL one (each test on a
// fresh data directory or database). Admission and idempotency, claim order
// and the express lane, the fence of a run's end, a lost lease and its
// rescue, restart recovery, cancel of jobs and sweeps (one landing while a
// chunk is claimed too), a sweep's chunks;
// then, through the server on each engine, event streams with
// Last-Event-ID and shutdown.
#include <doctest/doctest.h>

#include <atomic>
#include <functional>
#include <future>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>
#include <utility>

#include <unistd.h>

#include "engine.hpp"
#include "local_engine.hpp"
#include "metrics.hpp"
#include "otoc/codec/sweep.hpp"
#include "pg_engine.hpp"
#include "pg_support.hpp"
#include "sqlite_store.hpp"
#include "support.hpp"
#include "sweeps.hpp"

using namespace otoc;
using namespace otoc::server;
using test::json;
using Clock = std::chrono::steady_clock;

namespace {

// One engine's home (a data directory, or a database) and how to open it
// again there, as a restarted node would.
struct Home {
  std::string name;
  test::TempDir dir;
  std::string url;  // PostgreSQL: its database
  bool many_nodes() const { return !url.empty(); }
  std::unique_ptr<Engine> open(const std::string& node = "n1", std::size_t queue_size = 1000,
                               std::size_t max_queued_points = 0) {
    NodeOptions o;
    o.node_id = node;
    o.workers = 1;
    o.queue_size = queue_size;
    o.max_queued_points = max_queued_points;
    std::unique_ptr<Engine> e;
    if (url.empty()) {
      e = open_local_engine(open_sqlite_store(dir.path), o);
    } else {
      o.lease_seconds = 2;
      e = open_pg_engine(url, o);
    }
    e->start();
    return e;
  }
};

std::vector<std::unique_ptr<Home>> homes() {
  std::vector<std::unique_ptr<Home>> out;
  out.push_back(std::make_unique<Home>());
  out.back()->name = "local";
  out.push_back(std::make_unique<Home>());
  out.back()->name = "postgresql";
  out.back()->url = test::pg::fresh_database();
  return out;
}

JobRecord job(int i, const std::string& key = "", double work = 0) {
  JobRecord r;
  r.id = "05" + std::string(4 - std::to_string(i).size(), '0') + std::to_string(i);
  r.problem = ProblemKind::propaganda;
  r.request = R"({"preset":"fig4a"})";
  r.spec = R"({"solver":{"iterations":2}})";
  r.idempotency_key = key;
  r.created_ms = 1'700'000'000'000 + i;
  r.work = work;
  return r;
}

SweepRecord sweep_record(const std::string& id, std::size_t points) {
  SweepRecord s;
  s.id = id;
  s.request = s.document = "{}";  // never read by the engine
  s.created_ms = 1'700'000'000'000;
  s.points = points;
  return s;
}

// What a listener heard from its engine's threads.
struct Heard final : EngineListener {
  std::mutex mu;
  std::set<std::string> cancels;
  std::set<std::int64_t> lost;
  void cancel_heard(const std::string& id) override {
    std::lock_guard lock(mu);
    cancels.insert(id);
  }
  void lease_lost(std::int64_t token) override {
    std::lock_guard lock(mu);
    lost.insert(token);
  }
  void relayed(const std::string&, const std::string&) override {}
  template <typename F>
  bool within(std::chrono::seconds limit, F f) {
    for (const auto until = Clock::now() + limit; Clock::now() < until;) {
      {
        std::lock_guard lock(mu);
        if (f()) return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return false;
  }
};

// A chunk write, waited for (the local engine commits it on its writer thread).
ChunkWrite write(Engine& e, const SweepChunk& k, std::vector<ChunkPoint> points, ChunkEnd end) {
  std::promise<ChunkWrite> done;
  auto written = done.get_future();
  e.write_chunk(k, std::move(points), end, [&](const ChunkWrite& w) { done.set_value(w); });
  return written.get();
}

ChunkPoint point(std::size_t index, bool ok = true) {
  return {{index, ok ? JobStatus::succeeded : JobStatus::failed, R"({"J":1})"}, ""};
}

JobRecord ended(JobRecord r, JobStatus status) {
  r.status = status;
  r.finished_ms = r.created_ms + 10;
  return r;
}

// Waits until `f()` (an engine read) holds; false after `limit`.
template <typename F>
bool eventually(std::chrono::seconds limit, F f) {
  for (const auto until = Clock::now() + limit; Clock::now() < until;) {
    if (f()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

}  // namespace

TEST_CASE("engine: an admission is durable, bounded by the queue, and a key's first one wins") {
  for (auto& home : homes()) {
    CAPTURE(home->name);
    {
      auto e = home->open("n1", 5);
      CHECK_FALSE(e->insert_job(job(1, "key")).earlier);
      // The same key again: nothing inserted, the first request answers
      // (the service compares the bodies).
      JobRecord again = job(2, "key");
      again.request = R"({"other":1})";
      auto second = e->insert_job(again);
      REQUIRE(second.earlier);
      CHECK(second.earlier->id == job(1).id);
      CHECK(second.earlier->request == job(1).request);
      CHECK_FALSE(e->job(job(2).id));
      // Writers at once, all with one key: one row, the others told its id.
      std::vector<std::thread> writers;
      std::mutex mu;
      std::multiset<std::string> firsts;
      for (int i = 3; i < 7; ++i)
        writers.emplace_back([&, i] {
          auto in = e->insert_job(job(i, "shared"));
          std::lock_guard lock(mu);
          firsts.insert(in.earlier ? in.earlier->id : job(i).id);
          CHECK_FALSE(in.full);
        });
      for (auto& t : writers) t.join();
      writers.clear();
      REQUIRE(firsts.size() == 4);
      CHECK(firsts.count(*firsts.begin()) == 4);
      CHECK(e->job(*firsts.begin()));
      CHECK(e->queued() == 2);
      // Writers at once without keys: five queued at most, so at most three
      // of six more get in (PostgreSQL's count, read every 100 ms, may err
      // on the side of a full queue while they commit) ...
      std::atomic<int> full{0};
      for (int i = 11; i < 17; ++i)
        writers.emplace_back([&, i] { full += e->insert_job(job(i)).full; });
      for (auto& t : writers) t.join();
      CHECK(full >= 3);
      CHECK(e->queued() == std::size_t(8 - full));
      // ... and one at a time, once counted again, exactly up to the bound.
      std::this_thread::sleep_for(std::chrono::milliseconds(150));
      for (int i = 30; i < 40 && !e->insert_job(job(i)).full;) ++i;
      CHECK(e->queued() == 5);
      CHECK(e->insert_job(job(20)).full);
      // A key's replay answers even when the queue is full.
      auto replay = e->insert_job(job(21, "key"));
      CHECK_FALSE(replay.full);
      REQUIRE(replay.earlier);
      CHECK(replay.earlier->id == job(1).id);
    }
    auto e = home->open();  // reopened: every admission was durable
    CHECK(e->queued() == 5);
    CHECK(e->jobs({}, 100, "").size() == 5);
    REQUIRE(e->job(job(1).id));
    CHECK(e->job(job(1).id)->record.idempotency_key == "key");
    CHECK(e->insert_job(job(40, "key")).earlier->id == job(1).id);  // the key outlives a restart
  }
}

TEST_CASE("engine: a sweep's admission is bounded by its points; a key's first one wins, at once") {
  for (auto& home : homes()) {
    CAPTURE(home->name);
    auto e = home->open("n1", 1000, 100);
    CHECK_FALSE(e->insert_sweep(sweep_record("07A", 60)).full);
    // Identical requests at once with one key: one sweep, every other one
    // told its id; each round a new key.
    auto at_once = [&](const std::string& key, std::size_t points, int round) {
      std::vector<std::thread> writers;
      std::mutex mu;
      std::vector<Admitted<SweepRecord>> answers;
      for (int i = 0; i < 6; ++i)
        writers.emplace_back([&, i] {
          SweepRecord r =
              sweep_record("07" + key + std::to_string(round) + std::to_string(i), points);
          r.idempotency_key = key;
          auto in = e->insert_sweep(r);
          std::lock_guard lock(mu);
          answers.push_back(std::move(in));
        });
      for (auto& t : writers) t.join();
      return answers;
    };
    std::set<std::string> ids;
    std::size_t firsts = 0;
    for (const auto& in : at_once("k", 30, 0)) {
      CHECK_FALSE(in.full);
      firsts += !in.earlier;
      if (in.earlier) ids.insert(in.earlier->id);
    }
    CHECK(firsts == 1);
    REQUIRE(ids.size() == 1);
    CHECK(e->sweep(*ids.begin()));
    CHECK(e->queued_points() == 90);
    // Past the bound: refused, each of them; the key stays free.
    CHECK(e->insert_sweep(sweep_record("07B", 11)).full);
    for (const auto& in : at_once("f", 11, 1)) {
      CHECK(in.full);
      CHECK_FALSE(in.earlier);
    }
    CHECK(e->sweeps({}, 100, "").size() == 2);
    // A replay answers while the queue is full; within the bound one gets in.
    SweepRecord replay = sweep_record("07C", 30);
    replay.idempotency_key = "k";
    auto again = e->insert_sweep(replay);
    CHECK_FALSE(again.full);
    REQUIRE(again.earlier);
    CHECK(again.earlier->id == *ids.begin());
    CHECK_FALSE(e->insert_sweep(sweep_record("07D", 10)).full);
    CHECK(e->queued_points() == 100);
  }
}

TEST_CASE(
    "engine: claims take the oldest job first, each once, and the express lane the oldest short") {
  for (auto& home : homes()) {
    CAPTURE(home->name);
    auto e = home->open();
    // Work: unknown (queued without an estimate), long, short, shorter.
    e->insert_job(job(0));
    e->insert_job(job(1, "", 1e9));
    e->insert_job(job(2, "", 100));
    e->insert_job(job(3, "", 50));
    // The oldest within the work, not the shortest; then the other; never
    // the long or the unknown one.
    CHECK(e->claim(1000)->record.id == job(2).id);
    CHECK(e->claim(1000)->record.id == job(3).id);
    CHECK_FALSE(e->claim(1000));
    const Claimed any = *e->claim(0);
    CHECK(any.record.id == job(0).id);
    CHECK(any.record.status == JobStatus::running);
    CHECK(any.record.attempts == 1);
    CHECK(any.record.started_ms > 0);
    CHECK(e->job(job(0).id)->record.status == JobStatus::running);
    CHECK(e->claim(0)->record.id == job(1).id);
    CHECK_FALSE(e->claim(0));

    // Claimers at once: each job to exactly one of them.
    for (int i = 20; i < 60; ++i) e->insert_job(job(i));
    std::mutex mu;
    std::multiset<std::string> claimed;
    std::vector<std::thread> claimers;
    for (int n = 0; n < 4; ++n)
      claimers.emplace_back([&] {
        while (auto got = e->claim(0)) {
          std::lock_guard lock(mu);
          claimed.insert(got->record.id);
        }
      });
    for (auto& t : claimers) t.join();
    CHECK(claimed.size() == 40);
    CHECK(std::set<std::string>(claimed.begin(), claimed.end()).size() == 40);
    CHECK(e->queued() == 0);
  }
}

TEST_CASE("engine: a run's end is written once, under its lease's token, and only then shows") {
  for (auto& home : homes()) {
    CAPTURE(home->name);
    auto e = home->open();
    e->insert_job(job(1));
    const Claimed run = *e->claim(0);
    JobRecord end = ended(run.record, JobStatus::succeeded);
    CHECK_FALSE(e->finish(end, {"{\"by\":\"stale\"}", "", {}}, run.token + 1));  // not its lease
    CHECK(e->job(job(1).id)->record.status == JobStatus::running);
    CHECK(e->finish(end, {"{\"by\":\"run\"}", "", {}}, run.token));
    CHECK_FALSE(e->finish(end, {"{\"by\":\"again\"}", "", {}}, run.token));  // ended once
    const auto now = e->job(job(1).id);
    CHECK(now->record.status == JobStatus::succeeded);
    CHECK(now->owner == "");
    CHECK(e->result(job(1).id)->legacy == "{\"by\":\"run\"}");
    // Queued again (a shutdown interrupted it): under its token only, and
    // claimed again with one attempt more.
    e->insert_job(job(2));
    const Claimed second = *e->claim(0);
    CHECK_FALSE(e->requeue(job(2).id, second.token + 1));
    CHECK(e->requeue(job(2).id, second.token));
    CHECK(e->job(job(2).id)->record.status == JobStatus::queued);
    const Claimed third = *e->claim(0);
    CHECK(third.record.id == job(2).id);
    CHECK(third.record.attempts == 2);
    CHECK(third.token != second.token);
  }
}

TEST_CASE(
    "engine: a run lost to a crash is queued again, its attempt counted, the old lease fenced") {
  for (auto& home : homes()) {
    CAPTURE(home->name);
    Claimed lost;
    std::unique_ptr<Engine> other;
    {
      auto crashed = home->open("n1");
      crashed->insert_job(job(1));
      lost = *crashed->claim(0);
      // Closed without ending the run: a kill -9, as far as the job knows.
    }
    other = home->open("n2");  // one node: its restart recovers the job
    if (home->many_nodes())    // many: the lease runs out, and another node rescues it
      test::pg::query(home->url,
                      "UPDATE jobs SET lease_until = clock_timestamp() - interval '1 second'");
    CHECK(eventually(std::chrono::seconds(10),
                     [&] { return other->job(job(1).id)->record.status == JobStatus::queued; }));
    const Claimed again = *other->claim(0);
    CHECK(again.record.id == job(1).id);
    CHECK(again.record.attempts == 2);
    CHECK(again.token != lost.token);
    CHECK_FALSE(other->finish(ended(lost.record, JobStatus::succeeded), {}, lost.token));
    CHECK(other->finish(ended(again.record, JobStatus::succeeded), {}, again.token));
  }
}

TEST_CASE("engine: an annotation is durable, outlives the run it was written during, and clears") {
  for (auto& home : homes()) {
    CAPTURE(home->name);
    auto e = home->open();
    e->insert_job(job(1));
    const Claimed run = *e->claim(0);
    const JobAnnotation note{"baseline", "C2 as in the paper", {"paper", "fig4"}};
    EngineJob out;
    CHECK(e->annotate(job(1).id, note, out));
    CHECK(out.record.annotation == note);
    CHECK(out.record.status == JobStatus::running);
    // The run's end carries no annotation of its own: the one written stays.
    CHECK(e->finish(ended(run.record, JobStatus::succeeded), {"{}", "", {}}, run.token));
    CHECK(e->job(job(1).id)->record.annotation == note);
    CHECK(e->jobs({}, 10, "")[0].record.annotation == note);
    CHECK_FALSE(e->annotate("05nope", note, out));
    e.reset();
    e = home->open();  // as a restarted node reads it back
    CHECK(e->job(job(1).id)->record.annotation == note);
    CHECK(e->annotate(job(1).id, {}, out));
    CHECK(out.record.annotation.empty());
    e.reset();
    e = home->open();
    CHECK(e->job(job(1).id)->record.annotation.empty());
  }
}

TEST_CASE("engine: on many nodes a lease taken over is heard of by its old owner, and fenced") {
  auto home = std::move(homes()[1]);
  Heard heard;
  auto owner = [&] {
    NodeOptions o;
    o.node_id = "owner";
    o.lease_seconds = 1.2;  // renewed every 0.4 s
    auto e = open_pg_engine(home->url, o);
    e->subscribe(&heard);
    e->start();
    return e;
  }();
  owner->insert_job(job(1));
  const Claimed run = *owner->claim(0);
  // What a rescue does, on the database: the owner's next heartbeat finds
  // its lease gone and says so.
  test::pg::query(home->url,
                  "UPDATE jobs SET status = 'queued', lease_owner = NULL, lease_until = NULL");
  CHECK(heard.within(std::chrono::seconds(10), [&] { return heard.lost.count(run.token) == 1; }));
  auto other = home->open("other");
  const Claimed taken = *other->claim(0);
  CHECK(taken.record.id == job(1).id);
  CHECK_FALSE(owner->finish(ended(run.record, JobStatus::succeeded), {}, run.token));
  // A cancel asked on another node reaches the node running the job.
  owner->insert_job(job(2));
  const Claimed second = *owner->claim(0);
  EngineJob out;
  CHECK(other->cancel_or_delete(job(2).id, out) == Removal::cancelling);
  CHECK(out.cancel_requested);
  CHECK(out.owner == "owner");
  CHECK(heard.within(std::chrono::seconds(10), [&] { return heard.cancels.count(job(2).id); }));
  CHECK(owner->finish(ended(second.record, JobStatus::cancelled), {}, second.token));
}

TEST_CASE("engine: cancel takes a queued job out at once, asks a running one, deletes a finished") {
  for (auto& home : homes()) {
    CAPTURE(home->name);
    auto e = home->open();
    EngineJob out;
    CHECK(e->cancel_or_delete("05NONE", out) == Removal::missing);
    e->insert_job(job(1));
    CHECK(e->cancel_or_delete(job(1).id, out) == Removal::cancelled);
    CHECK(out.record.status == JobStatus::cancelled);
    CHECK(out.record.finished_ms > 0);
    CHECK_FALSE(e->claim(0));  // no longer queued
    CHECK(e->job(job(1).id)->record.status == JobStatus::cancelled);

    e->insert_job(job(2));
    const Claimed run = *e->claim(0);
    CHECK(e->cancel_or_delete(job(2).id, out) == Removal::cancelling);
    CHECK(out.cancel_requested);
    CHECK(e->job(job(2).id)->cancel_requested);
    CHECK(e->finish(ended(run.record, JobStatus::cancelled), {}, run.token));
    CHECK(e->cancel_or_delete(job(2).id, out) == Removal::deleted);
    CHECK_FALSE(e->job(job(2).id));
    CHECK(e->cancel_or_delete(job(1).id, out) == Removal::deleted);
    CHECK(e->jobs({}, 10, "").empty());
  }
}

TEST_CASE("engine: a sweep's chunks are claimed in order, written under their lease, and end it") {
  for (auto& home : homes()) {
    CAPTURE(home->name);
    auto e = home->open();
    CHECK_FALSE(e->insert_sweep(sweep_record("06A", 3)).earlier);
    SweepRecord keyed = sweep_record("06B", 2);
    keyed.idempotency_key = "k";
    CHECK_FALSE(e->insert_sweep(keyed).earlier);
    keyed.id = "06C";
    CHECK(e->insert_sweep(keyed).earlier->id == "06B");

    // Three points, a chunk each: the oldest sweep's first.
    SweepChunk a = *e->claim_chunk(), b = *e->claim_chunk();
    CHECK(a.sweep_id == "06A");
    CHECK(a.lo == 0);
    CHECK(a.todo == std::vector<std::size_t>{0});
    CHECK(b.lo == 1);
    CHECK(e->sweep("06A")->record.status == JobStatus::running);
    CHECK(e->sweep("06A")->running == 2);
    CHECK(write(*e, a, {point(0)}, ChunkEnd::over).held);
    SweepChunk stale = b;
    stale.token += 1;
    CHECK_FALSE(write(*e, stale, {point(1)}, ChunkEnd::over).held);  // not its lease
    // A release gives the rest back, not counted as an attempt.
    CHECK(write(*e, b, {}, ChunkEnd::release).held);
    SweepChunk b2 = *e->claim_chunk();
    CHECK(b2.lo == 1);
    CHECK(b2.attempts == 1);
    CHECK(write(*e, b2, {point(1, false)}, ChunkEnd::none).held);  // more to come
    CHECK(e->sweep_point("06A", 1)->status == JobStatus::failed);
    CHECK(write(*e, b2, {}, ChunkEnd::over).held);
    SweepChunk c = *e->claim_chunk();
    CHECK(c.lo == 2);
    const ChunkWrite last = write(*e, c, {point(2)}, ChunkEnd::over);
    CHECK(last.ended == JobStatus::succeeded);
    const EngineSweep s = *e->sweep("06A");
    CHECK(s.record.status == JobStatus::succeeded);
    CHECK(s.record.finished_ms > 0);
    CHECK(s.succeeded == 2);
    CHECK(s.failed == 1);
    CHECK(e->sweep_points("06A").size() == 3);
    CHECK(e->sweep_counts()[JobStatus::succeeded] == 1);
    CHECK(e->point_bytes("06A") > 0);

    // Cancelled with a chunk running: the queued one is cancelled, the
    // running one hears it at its write and ends the sweep with its end.
    SweepChunk k = *e->claim_chunk();
    CHECK(k.sweep_id == "06B");
    EngineSweep out;
    CHECK(e->cancel_or_delete_sweep("06B", out) == Removal::cancelled);
    CHECK(out.record.status == JobStatus::cancelled);
    CHECK(out.record.finished_ms == 0);  // a chunk still runs
    CHECK_FALSE(e->claim_chunk());
    const ChunkWrite w = write(*e, k, {}, ChunkEnd::over);
    CHECK(w.cancel_requested);
    CHECK(w.ended == JobStatus::cancelled);
    CHECK(e->sweep("06B")->record.finished_ms > 0);
    CHECK(e->cancel_or_delete_sweep("06B", out) == Removal::deleted);
    CHECK_FALSE(e->sweep("06B"));
    CHECK(e->sweeps({}, 10, "").size() == 1);
  }
}

TEST_CASE("engine: a sweep's points not yet written when its node died are solved again") {
  for (auto& home : homes()) {
    CAPTURE(home->name);
    {
      auto crashed = home->open("n1");
      crashed->insert_sweep(sweep_record("07A", 300));  // chunks of 8
      SweepChunk k = *crashed->claim_chunk();
      REQUIRE(k.todo.size() == 8);
      CHECK(write(*crashed, k, {point(0), point(1)}, ChunkEnd::none).held);
    }  // closed holding the chunk: a kill -9, as far as the chunk knows
    auto other = home->open("n2");
    if (home->many_nodes())
      test::pg::query(home->url,
                      "UPDATE sweep_chunks SET lease_until = clock_timestamp() -"
                      " interval '1 second' WHERE state = 'running'");
    std::optional<SweepChunk> again;
    CHECK(eventually(std::chrono::seconds(10), [&] {
      again = other->claim_chunk();
      return again && again->lo == 0;
    }));
    REQUIRE(again);
    CHECK(again->todo == std::vector<std::size_t>{2, 3, 4, 5, 6, 7});
    CHECK(other->sweep_points("07A").size() == 2);
  }
}

namespace {

// A server on each engine, for what the services add: streams, shutdown.
test::TestServer server_on(Home& home, int workers = 1) {
  return test::TestServer(home.dir.path, [&home, workers](otoc::server::Config& c) {
    c.workers = workers;
    c.express_work = 0;
    if (home.many_nodes()) c.database_url = home.url;
  });
}

std::vector<std::pair<std::string, json>> read_stream(int port, const std::string& id,
                                                      const std::string& last_event_id = "") {
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(30);
  httplib::Headers headers;
  if (!last_event_id.empty()) headers.emplace("Last-Event-ID", last_event_id);
  std::string text;
  auto res =
      c.Get(("/api/v1/jobs/" + id + "/events").c_str(), headers, [&](const char* d, size_t n) {
        text.append(d, n);
        return true;
      });
  REQUIRE(res);
  std::vector<std::pair<std::string, json>> out;
  std::string name, id_line;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("event: ", 0) == 0) name = line.substr(7);
    if (line.rfind("id: ", 0) == 0) id_line = line.substr(4);
    if (line.rfind("data: ", 0) == 0) {
      json data = json::parse(line.substr(6));
      // Numbers, and done's "done".
      if (!id_line.empty())
        data["_id"] = id_line == "done" ? json(id_line) : json(std::stoull(id_line));
      out.emplace_back(name, std::move(data));
      id_line.clear();
    }
  }
  return out;
}

}  // namespace

TEST_CASE(
    "engine: through the server, a stream on a queued job sees it start, every iteration, "
    "and its end, and Last-Event-ID resumes after what a client saw") {
  for (auto& home : homes()) {
    CAPTURE(home->name);
    auto s = server_on(*home);
    auto blocker = test::submit(s.http(), test::long_spec());
    test::wait_job(s.http(), blocker, [](const json& j) { return j["status"] == "running"; });
    const std::string id = test::submit(s.http(), test::quick_spec("fig4a", 6));
    std::vector<std::pair<std::string, json>> events;
    std::thread reader([&] { events = read_stream(s.port(), id); });
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    CHECK(s.http().Delete(("/api/v1/jobs/" + blocker).c_str())->status == 202);
    reader.join();
    REQUIRE(events.size() >= 3);
    CHECK(events.front().first == "status");
    CHECK(events.front().second["status"] == "queued");
    std::vector<int> ks;
    std::uint64_t after_k2 = 0;
    for (const auto& [name, data] : events)
      if (name == "iteration") {
        ks.push_back(data["k"].get<int>());
        if (ks.back() == 2) after_k2 = data["_id"].get<std::uint64_t>();
      }
    CHECK(ks == std::vector<int>{0, 1, 2, 3, 4, 5, 6});
    CHECK(events.back().first == "done");
    CHECK(events.back().second["status"] == "succeeded");
    // Finished: a reconnect gets what it missed, k = 3..6, then the same end.
    auto late = read_stream(s.port(), id, std::to_string(after_k2));
    REQUIRE(late.size() == 5);
    for (int i = 0; i < 4; ++i) {
      CHECK(late[i].first == "iteration");
      CHECK(late[i].second["k"] == 3 + i);
      CHECK(late[i].second["_id"] == after_k2 + 1 + i);
    }
    CHECK(late[4].first == "done");
    CHECK(late[4].second["_id"] == "done");
    CHECK(events.back().second["_id"] == "done");
  }
}

TEST_CASE(
    "engine: through the server, shutdown leaves a running job and a sweep queued, and the "
    "next start on the same engine finishes both") {
  for (auto& home : homes()) {
    CAPTURE(home->name);
    std::string job_id, sweep_id;
    {
      auto s = server_on(*home, 2);
      job_id = test::submit(s.http(), test::quick_spec("fig2a", 100000));  // interrupted
      auto sweep = test::post_json(
          s.http(), "/api/v1/sweeps",
          {{"base", {{"preset", "fig4a"}, {"overrides", {{"solver", {{"iterations", 3}}}}}}},
           {"axes", {{{"path", "/game/theta"}, {"linspace", {0.3, 0.9, 40}}}}}});
      REQUIRE(sweep->status == 202);
      sweep_id = test::body_of(sweep)["id"];
      test::wait_job(s.http(), job_id, [](const json& j) { return j["status"] == "running"; });
      s.stop(std::chrono::milliseconds(100));  // grace shorter than the solve
    }
    auto s = server_on(*home, 2);
    const json status = test::body_of(s.http().Get(("/api/v1/jobs/" + job_id).c_str()));
    CHECK((status["status"] == "queued" || status["status"] == "running"));
    json end = test::wait_job(s.http(), job_id, test::is_finished, std::chrono::seconds(60));
    CHECK(end["status"] == "succeeded");
    CHECK(end["attempts"] == 2);
    json sweep;
    CHECK(eventually(std::chrono::seconds(60), [&] {
      sweep = test::body_of(s.http().Get(("/api/v1/sweeps/" + sweep_id).c_str()));
      return sweep["status"] == "succeeded";
    }));
    CHECK(sweep["counts"]["succeeded"] == 40);
  }
}

namespace {

// An engine that runs `after_claim` once, as a chunk's claim returns and
// before the sweep service holds the chunk: a DELETE landing between the
// two, as one sent right after the submission can.
struct ClaimRace final : Engine {
  Engine& e;
  std::function<void()> after_claim;
  explicit ClaimRace(Engine& inner) : e(inner) {}
  const NodeOptions& node() const override { return e.node(); }
  const char* store_name() const override { return e.store_name(); }
  void start() override {}
  void stop() override {}
  bool healthy() override { return e.healthy(); }
  std::vector<NodeRow> nodes() override { return e.nodes(); }
  Admitted<JobRecord> insert_job(const JobRecord& r) override { return e.insert_job(r); }
  std::optional<EngineJob> job(const std::string& id) override { return e.job(id); }
  std::vector<EngineJob> jobs(const std::set<JobStatus>& s, std::size_t n,
                              const std::string& c) override {
    return e.jobs(s, n, c);
  }
  std::optional<StoredResult> result(const std::string& id) override { return e.result(id); }
  std::size_t queued() override { return e.queued(); }
  std::optional<Claimed> claim(double w) override { return e.claim(w); }
  bool finish(const JobRecord& r, const StoredResult& s, std::int64_t t) override {
    return e.finish(r, s, t);
  }
  bool requeue(const std::string& id, std::int64_t t) override { return e.requeue(id, t); }
  Removal cancel_or_delete(const std::string& id, EngineJob& out) override {
    return e.cancel_or_delete(id, out);
  }
  bool annotate(const std::string& id, const JobAnnotation& a, EngineJob& out) override {
    return e.annotate(id, a, out);
  }
  Admitted<SweepRecord> insert_sweep(const SweepRecord& r) override { return e.insert_sweep(r); }
  std::optional<EngineSweep> sweep(const std::string& id) override { return e.sweep(id); }
  std::vector<EngineSweep> sweeps(const std::set<JobStatus>& s, std::size_t n,
                                  const std::string& c) override {
    return e.sweeps(s, n, c);
  }
  std::map<JobStatus, std::size_t> sweep_counts() override { return e.sweep_counts(); }
  std::size_t queued_points() override { return e.queued_points(); }
  std::optional<PointRecord> sweep_point(const std::string& id, std::size_t i) override {
    return e.sweep_point(id, i);
  }
  std::vector<PointRecord> sweep_points(const std::string& id) override {
    return e.sweep_points(id);
  }
  std::optional<std::string> point_result(const std::string& id, std::size_t i) override {
    return e.point_result(id, i);
  }
  std::int64_t point_bytes(const std::string& id) override { return e.point_bytes(id); }
  std::optional<SweepChunk> claim_chunk() override {
    auto k = e.claim_chunk();
    if (k && after_claim) std::exchange(after_claim, {})();
    return k;
  }
  void write_chunk(const SweepChunk& k, std::vector<ChunkPoint> p, ChunkEnd end,
                   ChunkWritten done) override {
    e.write_chunk(k, std::move(p), end, std::move(done));
  }
  void forget(std::int64_t t) override { e.forget(t); }
  Removal cancel_or_delete_sweep(const std::string& id, EngineSweep& out) override {
    return e.cancel_or_delete_sweep(id, out);
  }
  void relay(const std::string& c, const std::vector<std::string>& p) override { e.relay(c, p); }
};

}  // namespace

TEST_CASE(
    "engine: a sweep cancelled while a worker claims its chunk stops that chunk's point, and "
    "no point is claimed after the cancel") {
  for (auto& home : homes()) {
    CAPTURE(home->name);
    auto inner = home->open();
    ClaimRace engine(*inner);
    Metrics metrics;
    SweepService sweeps(engine, metrics);
    // fig2a over 2,000 time units in logit coordinates (200,000 intervals):
    // each point climbs for minutes, each pass polls its stop hook.
    const json doc = {
        {"base",
         {{"preset", "fig2a"},
          {"overrides",
           {{"horizon", 2000}, {"solver", {{"coordinates", "logit"}, {"iterations", 100000}}}}}}},
        {"axes", {{{"path", "/game/theta"}, {"values", {0.4, 0.5, 0.6}}}}}};
    const std::string id = sweeps.submit(doc, codec::parse_sweep(doc), "").id;
    engine.after_claim = [&] { CHECK(sweeps.cancel_or_delete(id).first == Removal::cancelled); };
    Task task = sweeps.take(false);
    REQUIRE(task);
    CHECK(!engine.after_claim);
    std::atomic<bool> give_up{false};
    const Stop stop{[&] { return give_up ? StopRequest::preempt : StopRequest::none; }, {}};
    const double cpu0 = test::cpu_seconds(::getpid());
    auto ran = std::async(std::launch::async, [&] { task(stop); });
    // What it waits for: the point's first poll of its stop hook, within
    // u_0's first pass (every 2^14 intervals). Uncancelled, it runs on for
    // minutes; CPU time, not the wall clock, bounds it on a loaded machine.
    double spent = 0;
    for (const auto until = Clock::now() + std::chrono::seconds(120);
         ran.wait_for(std::chrono::milliseconds(20)) != std::future_status::ready &&
         Clock::now() < until && spent < 2.0;)
      spent = test::cpu_seconds(::getpid()) - cpu0;
    const bool stopped = ran.wait_for(std::chrono::seconds(0)) == std::future_status::ready;
    give_up = true;
    ran.get();
    CHECK_MESSAGE(stopped, "the point of a sweep cancelled during its claim ran on for "
                               << spent << " s of CPU");
    // Nothing left to claim: the other chunks were cancelled with the sweep.
    CHECK(!sweeps.take(false));
    json st;
    CHECK_MESSAGE(eventually(std::chrono::seconds(20),
                             [&] {
                               st = sweeps.status(id, false);
                               return st["counts"]["running"] == 0;
                             }),
                  st.dump());
    CHECK(st["status"] == "cancelled");
    CHECK(st["counts"]["cancelled"] == 3);
    CHECK(st["counts"]["succeeded"] == 0);
    CHECK(engine.sweep(id)->record.finished_ms != 0);
  }
}
