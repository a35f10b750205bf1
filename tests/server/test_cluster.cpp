// Many otoc-server processes on one PostgreSQL database: each
// node a real server binary, so that one can be killed with kill -9. The
// database's run log (job_runs) is the witness: who ran what, when.
#include <doctest/doctest.h>

#include <signal.h>

#include <algorithm>
#include <atomic>
#include <fstream>
#include <future>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <pqxx/pqxx>

#include "pg_pool.hpp"
#include "pg_queue.hpp"
#include "pg_support.hpp"
#include "support.hpp"

using namespace test;

namespace {

using Clock = std::chrono::steady_clock;

// One node: otoc-server on `url`, on a free port, logging to root/NAME.log.
class Node : public ServerProcess {
 public:
  Node(const std::filesystem::path& root, const std::string& url, const std::string& name,
       const std::vector<std::string>& extra)
      : ServerProcess(args(root, url, name, extra), root / (name + ".log")) {}

 private:
  static std::vector<std::string> args(const std::filesystem::path& root, const std::string& url,
                                       const std::string& name,
                                       const std::vector<std::string>& extra) {
    std::filesystem::create_directories(root / "static");
    std::vector<std::string> out = {"--port",
                                    "0",
                                    "--database-url",
                                    url,
                                    "--node-id",
                                    name,
                                    "--static-dir",
                                    (root / "static").string(),
                                    "--data-dir",
                                    (root / name).string(),
                                    "--lease-seconds",
                                    "2",
                                    "--log-level",
                                    "warn",
                                    "--retention-count",
                                    "0"};
    out.insert(out.end(), extra.begin(), extra.end());
    return out;
  }
};

std::string scalar(const std::string& url, const std::string& sql) {
  auto rows = pg::query(url, sql);
  REQUIRE(rows.size() == 1);
  return rows[0][0];
}

// Waits until `sql` (one number) reaches `want`; returns the last value.
long wait_count(const std::string& url, const std::string& sql, long want,
                std::chrono::seconds timeout) {
  long got = -1;
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    got = std::stol(scalar(url, sql));
    if (got >= want) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return got;
}

// Waits until `sql` (one number) reaches `want` while `progress` (one
// number that grows while the nodes work: points stored, say) keeps
// moving. The work waited for is bounded, not its wall time: a loaded
// machine (the workers run at nice 10) makes it slower, not stuck, so the
// wait gives up only after `stall` in which neither changed, and says so.
long wait_moving(const std::string& url, const std::string& sql, long want,
                 const std::function<long()>& progress, const std::string& what,
                 std::chrono::seconds stall) {
  long got = std::stol(scalar(url, sql)), moved = progress();
  for (auto last = Clock::now(); got < want;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    const long now = std::stol(scalar(url, sql)), work = progress();
    if (now != got || work != moved) last = Clock::now();
    got = now;
    moved = work;
    if (Clock::now() - last > stall) {
      MESSAGE("gave up: " << sql << " = " << got << " (waiting for " << want << "), and " << what
                          << " = " << moved << " unchanged for " << stall.count() << " s");
      break;
    }
  }
  return got;
}
long wait_moving(const std::string& url, const std::string& sql, long want,
                 const std::string& progress, std::chrono::seconds stall) {
  return wait_moving(
      url, sql, want, [&] { return std::stol(scalar(url, progress)); }, progress, stall);
}

// Polls job `id` on `c` (the node running it: its status shows each
// iterate) until `pred`, for as long as the status keeps changing: gives up
// after `stall` without a change, as wait_moving does.
json wait_job_moving(httplib::Client& c, const std::string& id,
                     const std::function<bool(const json&)>& pred, std::chrono::seconds stall) {
  json last = body_of(c.Get(("/api/v1/jobs/" + id).c_str()));
  for (auto moved = Clock::now(); !pred(last);) {
    REQUIRE_MESSAGE(Clock::now() - moved < stall, "job " << id << " unchanged for " << stall.count()
                                                         << " s, and not there yet: " << last);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    json now = body_of(c.Get(("/api/v1/jobs/" + id).c_str()));
    if (now != last) moved = Clock::now();
    last = std::move(now);
  }
  return last;
}

// Several seconds of solving on this machine: long enough to be killed mid-run.
// Long by construction, as support.cpp's long_spec(): at dt = 0.1 this job
// stalled after about a second on a quiet machine, before the kill it has to
// outlive. At dt = 0.01 an iteration takes about 0.1 s there and the line
// search never stalls, so 120 of them last some 12 s quiet, a minute loaded.
json slow_spec() {
  return {
      {"preset", "fig2a"},
      {"overrides",
       {{"horizon", 3000}, {"solver", {{"iterations", 120}, {"dt", 0.01}, {"alpha", 1e-300}}}}}};
}

// An event stream read in a thread: each event's kind, data and arrival time.
struct Stream {
  struct Event {
    std::string kind;
    json data;
    Clock::time_point at;
  };
  std::mutex mu;
  std::vector<Event> events;
  std::atomic<bool> done{false};
  std::thread thread;

  Stream(int port, const std::string& id) {
    thread = std::thread([this, port, id] {
      httplib::Client c("127.0.0.1", port);
      c.set_read_timeout(60);
      std::string buffer;
      c.Get(("/api/v1/jobs/" + id + "/events").c_str(), [&](const char* data, size_t n) {
        buffer.append(data, n);
        for (auto end = buffer.find("\n\n"); end != std::string::npos; end = buffer.find("\n\n")) {
          std::string block = buffer.substr(0, end);
          buffer.erase(0, end + 2);
          Event e{"", nullptr, Clock::now()};
          std::size_t pos = 0;
          while (pos < block.size()) {
            auto nl = block.find('\n', pos);
            std::string line = block.substr(pos, nl == std::string::npos ? nl : nl - pos);
            pos = nl == std::string::npos ? block.size() : nl + 1;
            if (line.rfind("event: ", 0) == 0) e.kind = line.substr(7);
            if (line.rfind("data: ", 0) == 0) e.data = json::parse(line.substr(6), nullptr, false);
          }
          if (e.kind.empty()) continue;  // a keep-alive comment
          std::lock_guard lock(mu);
          events.push_back(std::move(e));
        }
        return true;
      });
      done = true;
    });
  }
  ~Stream() {
    if (thread.joinable()) thread.join();
  }
  // The arrival time of each iteration k.
  std::map<int, Clock::time_point> iterations() {
    std::lock_guard lock(mu);
    std::map<int, Clock::time_point> out;
    for (const auto& e : events)
      if (e.kind == "iteration") out.emplace(e.data["k"].get<int>(), e.at);
    return out;
  }
  std::string last_kind() {
    std::lock_guard lock(mu);
    return events.empty() ? "" : events.back().kind;
  }
};

// Every NOTIFY on the events channel (otoc_events), counted by job: the
// payload's first line is the job's id. A LISTEN of the test's own, the
// witness of what the nodes send.
class EventNotifies {
 public:
  explicit EventNotifies(const std::string& url) {
    std::promise<void> listening;
    auto ready = listening.get_future();
    thread_ = std::thread([this, url, &listening] {
      pqxx::connection c(url);
      Receiver receiver(c, *this);
      listening.set_value();
      while (!stop_) c.await_notification(0, 100'000);
    });
    ready.wait();
  }
  ~EventNotifies() {
    stop_ = true;
    thread_.join();
  }
  int of(const std::string& id) {
    std::lock_guard lock(mu_);
    return per_job_.count(id) ? per_job_.at(id) : 0;
  }

 private:
  struct Receiver final : pqxx::notification_receiver {
    Receiver(pqxx::connection_base& c, EventNotifies& counts)
        : pqxx::notification_receiver(c, "otoc_events"), to(counts) {}
    void operator()(const std::string& payload, int) override {
      std::lock_guard lock(to.mu_);
      ++to.per_job_[payload.substr(0, payload.find('\n'))];
    }
    EventNotifies& to;
  };
  std::mutex mu_;
  std::map<std::string, int> per_job_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace

TEST_CASE(
    "cluster: three nodes, 1,000 short jobs round-robin, one node killed with kill -9: every "
    "job succeeds exactly once, no two runs of a job overlap, the dead node's jobs re-run within "
    "lease + 2 s") {
  const std::string url = pg::fresh_database();
  TempDir root;
  std::vector<std::unique_ptr<Node>> nodes;
  nodes.push_back(
      std::make_unique<Node>(root.path, url, "n0", std::vector<std::string>{"--workers", "1"}));
  // A slow job that surely runs on n0 when it dies: n0 is alone when it is queued.
  const std::string slow = submit(*nodes[0]->client(), slow_spec());
  REQUIRE(wait_count(url,
                     "SELECT count(*) FROM jobs WHERE status = 'running' AND lease_owner = 'n0'", 1,
                     std::chrono::seconds(20)) == 1);
  for (const char* name : {"n1", "n2"})
    nodes.push_back(
        std::make_unique<Node>(root.path, url, name, std::vector<std::string>{"--workers", "1"}));

  const int total = 1000;
  std::vector<std::thread> submitters;
  std::atomic<int> accepted{0};
  for (int n = 0; n < 3; ++n)
    submitters.emplace_back([&, n] {
      auto c = nodes[n]->client();
      for (int i = n; i < total; i += 3) {
        auto r = c->Post("/api/v1/jobs", quick_spec("fig4a", 1).dump(), "application/json");
        if (r && r->status == 202) ++accepted;
      }
    });
  const auto t0 = Clock::now();
  for (auto& t : submitters) t.join();
  REQUIRE(accepted == total);
  MESSAGE("1,000 submissions in " << std::chrono::duration<double>(Clock::now() - t0).count()
                                  << " s");
  // Mid-run: n0 dies with its slow job and whatever short one it has.
  wait_count(url, "SELECT count(*) FROM jobs WHERE status = 'succeeded'", 100,
             std::chrono::seconds(60));
  REQUIRE_MESSAGE(scalar(url, "SELECT lease_owner FROM jobs WHERE id = '" + slow + "'") == "n0",
                  "the slow job ended before the kill: make slow_spec() slower");
  nodes[0]->kill9();
  const std::string killed_at = scalar(url, "SELECT clock_timestamp()");

  // The rest, however slowly a loaded machine solves it (the workers run at
  // nice 10): the wait gives up only after 60 s in which no run started or
  // ended and the slow job's status on its node (its iterate) did not change.
  const auto progress = [&] {
    const long runs = std::stol(scalar(url, "SELECT count(*) + count(ended_at) FROM job_runs"));
    const std::string owner =
        scalar(url, "SELECT coalesce(lease_owner, '-') FROM jobs WHERE id = '" + slow + "'");
    for (std::size_t n = 1; n < nodes.size(); ++n)
      if (owner == "n" + std::to_string(n))
        if (auto r = nodes[n]->client()->Get(("/api/v1/jobs/" + slow).c_str()))
          return runs * 1'000'003 + long(std::hash<std::string>{}(r->body) % 1'000'003);
    return runs * 1'000'003;
  };
  CHECK(wait_moving(
            url, "SELECT count(*) FROM jobs WHERE status IN ('succeeded', 'failed', 'cancelled')",
            total + 1, progress, "runs started and ended, and the slow job's status",
            std::chrono::seconds(60)) == total + 1);
  CHECK(scalar(url, "SELECT count(*) FROM jobs WHERE status <> 'succeeded'") == "0");
  CHECK(scalar(url, "SELECT count(*) FROM jobs WHERE id = '" + slow + "' AND attempts = 2") == "1");
  // Exactly one successful run per job.
  CHECK(scalar(url,
               "SELECT count(*) FROM (SELECT job_id FROM job_runs WHERE outcome = 'succeeded'"
               " GROUP BY job_id HAVING count(*) <> 1) x") == "0");
  CHECK(scalar(url, "SELECT count(DISTINCT job_id) FROM job_runs WHERE outcome = 'succeeded'") ==
        std::to_string(total + 1));
  // No run of a job began before an earlier run of it had ended.
  CHECK(scalar(url,
               "SELECT count(*) FROM job_runs a JOIN job_runs b ON a.job_id = b.job_id AND"
               " a.lease_token < b.lease_token"
               " WHERE a.ended_at IS NULL OR b.started_at < a.ended_at") == "0");
  // The dead node's runs expired, and each of its jobs ran again within a
  // lease (2 s) + 2 s of the kill, so within lease + 2 s of its expiry.
  auto lost = pg::query(url, "SELECT a.job_id, extract(epoch FROM (b.started_at - '" + killed_at +
                                 "'::timestamptz)) FROM job_runs a JOIN job_runs b ON"
                                 " a.job_id = b.job_id AND b.attempt = a.attempt + 1"
                                 " WHERE a.node = 'n0' AND a.outcome = 'expired'");
  CHECK(lost.size() >= 1);  // the slow job at least
  for (const auto& row : lost) {
    CAPTURE(row[0]);
    CHECK(std::stod(row[1]) <= 2.0 + 2.0);
  }
  MESSAGE("the slow job's runs (node, seconds): " << pg::query(
              url,
              "SELECT string_agg(node || ' ' || round(extract(epoch FROM ended_at -"
              " started_at)::numeric, 1), ', ' ORDER BY attempt) FROM job_runs"
              " WHERE job_id = '" +
                  slow + "'")[0][0]);
  CHECK(scalar(url, "SELECT count(*) FROM job_runs WHERE node = 'n0' AND ended_at IS NULL") == "0");
  // The live nodes: the two survivors.
  json listed = body_of(nodes[1]->client()->Get("/api/v1/nodes"));
  std::set<std::string> live;
  for (const auto& n : listed["nodes"]) live.insert(n["id"].get<std::string>());
  CHECK(live == std::set<std::string>{"n1", "n2"});
}

TEST_CASE(
    "cluster: an api node streams every iteration of a job a worker node runs (from k = 0 also "
    "when opened mid-run), the worker relays only watched jobs' events, a cancel sent to the api "
    "node stops the job there, and idempotency keys hold across nodes") {
  const std::string url = pg::fresh_database();
  EventNotifies notifies(url);
  TempDir root;
  Node api(root.path, url, "api", {"--role", "api"});
  Node worker(root.path, url, "worker", {"--role", "worker", "--workers", "1"});
  Node api2(root.path, url, "api2", {"--role", "api"});  // for the stream opened mid-run
  auto a = api.client();
  auto b = worker.client();
  json health = body_of(a->Get("/api/v1/health"));
  CHECK(health["node"]["id"] == "api");
  CHECK(health["node"]["role"] == "api");
  CHECK(health["workers"] == 0);

  // The worker's one thread is busy with a job that runs until cancelled, so
  // the next job waits in the queue while its streams open.
  const std::string blocker = submit(*a, long_spec());
  wait_job(*a, blocker, [](const json& j) { return j["status"] == "running"; });
  // About 0.1 s an iteration quiet (as slow_spec()): a stream opened after
  // a few of them is late.
  const int K = 20;
  const std::string followed = submit(
      *a,
      {{"preset", "fig2a"},
       {"overrides",
        {{"horizon", 3000}, {"solver", {{"iterations", K}, {"dt", 0.01}, {"alpha", 1e-300}}}}}});
  Stream on_api(api.port(), followed), on_worker(worker.port(), followed);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // both streams open

  // A cancel sent to the api node stops the solve on the worker node.
  const auto cancel_sent = Clock::now();
  auto del = a->Delete(("/api/v1/jobs/" + blocker).c_str());
  REQUIRE(del);
  CHECK(del->status == 202);
  json stopped = wait_job(*a, blocker, is_finished, std::chrono::seconds(20));
  CHECK(stopped["status"] == "cancelled");
  CHECK(Clock::now() - cancel_sent < std::chrono::seconds(5));

  // A stream opened on a second api node after the job has done a few
  // iterations on the worker: the worker replays its ring for the new
  // watcher, so this stream too starts at k = 0.
  json mid = wait_job_moving(
      *b, followed,
      [](const json& j) {
        return is_finished(j) || (j["progress"]["iterate"].is_object() &&
                                  j["progress"]["iterate"]["k"].get<int>() >= 4);
      },
      std::chrono::seconds(60));
  REQUIRE_MESSAGE(mid["status"] == "running", "the job ended before the late stream opened");
  Stream late(api2.port(), followed);

  CHECK(wait_job_moving(*b, followed, is_finished, std::chrono::seconds(60))["status"] ==
        "succeeded");
  on_api.thread.join();
  on_worker.thread.join();
  late.thread.join();
  CHECK(on_api.last_kind() == "done");
  CHECK(late.last_kind() == "done");
  auto opened_late = late.iterations();
  CHECK(opened_late.size() == std::size_t(K + 1));
  if (!opened_late.empty()) {
    CHECK(opened_late.begin()->first == 0);
    CHECK(opened_late.rbegin()->first == K);
  }
  // Each iteration once, in order: the api node, which had every event,
  // also heard the replay for api2, and dropped it.
  for (Stream* s : {&on_api, &late}) {
    std::lock_guard lock(s->mu);
    std::vector<int> ks;
    for (const auto& e : s->events)
      if (e.kind == "iteration") ks.push_back(e.data["k"].get<int>());
    CAPTURE(ks.size());
    CHECK(std::is_sorted(ks.begin(), ks.end()));
    CHECK(std::adjacent_find(ks.begin(), ks.end()) == ks.end());
  }
  // Relayed on demand: the followed job's events went out, the blocker's
  // (which no other node streamed) never did.
  CHECK(notifies.of(followed) > 0);
  CHECK(notifies.of(blocker) == 0);
  auto far = on_api.iterations(), near = on_worker.iterations();
  // Every iteration, k = 0 (u_0) to K, relayed from the worker node.
  CHECK(far.size() == std::size_t(K + 1));
  CHECK(near.size() == std::size_t(K + 1));
  if (!far.empty()) {
    CHECK(far.begin()->first == 0);
    CHECK(far.rbegin()->first == K);
  }
  // How late the relayed events arrive, against the owner's own stream:
  // a starvation bound here; scripts/cluster_bench.sh measures it.
  for (const auto& [k, at] : far)
    if (near.count(k)) CHECK(at - near.at(k) < std::chrono::milliseconds(1000));

  // One Idempotency-Key sent to both nodes at once: one job.
  const httplib::Headers key = {{"Idempotency-Key", "across-nodes"}};
  std::string ids[2];
  std::thread t0(
      [&] { ids[0] = body_of(post_json(*a, "/api/v1/jobs", quick_spec("fig4a", 1), key))["id"]; });
  std::thread t1([&] {
    auto c = worker.client();
    ids[1] = body_of(post_json(*c, "/api/v1/jobs", quick_spec("fig4a", 1), key))["id"];
  });
  t0.join();
  t1.join();
  CHECK(ids[0] == ids[1]);
  CHECK(scalar(url, "SELECT count(*) FROM jobs WHERE idempotency_key = 'across-nodes'") == "1");
  auto other = post_json(*b, "/api/v1/jobs", quick_spec("fig4a", 2), key);
  CHECK(other->status == 422);
  // Any node answers for any job: the result on the node that did not run it.
  wait_job(*a, ids[0], is_finished);
  auto r = a->Get(("/api/v1/jobs/" + ids[0] + "/result").c_str());
  REQUIRE(r);
  CHECK(r->status == 200);
  CHECK(json::parse(r->body)["J"].is_number());
}

TEST_CASE(
    "cluster: a node paused past its lease loses the job to another node and, resumed, writes "
    "nothing over the new owner's run") {
  const std::string url = pg::fresh_database();
  TempDir root;
  // A longer lease than the other tests': a node starved by a loaded machine
  // should not lose its lease by accident here.
  const std::vector<std::string> args = {"--workers", "1", "--lease-seconds", "4"};
  Node a(root.path, url, "a", args);
  const std::string slow = submit(*a.client(), slow_spec());
  REQUIRE(wait_count(url,
                     "SELECT count(*) FROM jobs WHERE status = 'running' AND lease_owner = 'a'", 1,
                     std::chrono::seconds(20)) == 1);
  Node b(root.path, url, "b", args);
  a.signal(SIGSTOP);  // no heartbeat: after its lease b rescues and runs the job
  const long taken =
      wait_count(url, "SELECT count(*) FROM jobs WHERE status = 'running' AND lease_owner = 'b'", 1,
                 std::chrono::seconds(20));
  a.signal(SIGCONT);
  REQUIRE(taken == 1);
  json end = wait_job_moving(*b.client(), slow, is_finished, std::chrono::seconds(60));
  CHECK(end["status"] == "succeeded");
  CHECK(end["attempts"] == 2);
  // a's run ended at the rescue; b's is the one success; nothing of a's came after.
  CHECK(scalar(url,
               "SELECT string_agg(node || ':' || outcome, ',' ORDER BY attempt) FROM job_runs"
               " WHERE job_id = '" +
                   slow + "'") == "a:expired,b:succeeded");
  // a stopped its solve once its heartbeat found the lease gone, and lives on.
  CHECK(body_of(a.client()->Get("/api/v1/health"))["running"] == 0);
}

TEST_CASE(
    "cluster: a node frozen inside housekeeping's transaction does not stop rescue on the "
    "others") {
  // Housekeeping takes a transaction-scoped advisory lock; a node stopped
  // (SIGSTOP, a paused VM) while inside that transaction would keep it, and
  // no node could rescue anything until it resumed. Stopping a real node at
  // that instant cannot be timed, so the frozen node here is a session
  // opened as every node's are (pg::with_session_timeouts) that takes the
  // lock and goes quiet; meanwhile node a, running a job, is stopped too.
  const std::string url = pg::fresh_database();
  TempDir root;
  const std::vector<std::string> args = {"--workers", "1", "--lease-seconds", "4"};
  Node a(root.path, url, "a", args);
  const std::string slow = submit(*a.client(), slow_spec());
  REQUIRE(wait_count(url,
                     "SELECT count(*) FROM jobs WHERE status = 'running' AND lease_owner = 'a'", 1,
                     std::chrono::seconds(20)) == 1);
  Node b(root.path, url, "b", args);
  std::promise<void> held;
  std::atomic<bool> release{false}, ended_by_server{false};
  std::thread frozen([&] {
    pqxx::connection c(otoc::server::pg::with_session_timeouts(url, 4));
    pqxx::work tx(c);
    // a's and b's housekeeping hold it for a moment each tick.
    while (!tx.exec_params1("SELECT pg_try_advisory_xact_lock($1)",
                            otoc::server::pg::kHousekeepingLock)[0]
                .as<bool>())
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    held.set_value();
    while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    try {
      tx.exec("SELECT 1");
    } catch (const std::exception&) {
      ended_by_server = true;  // idle in its transaction past a lease
    }
  });
  REQUIRE(held.get_future().wait_for(std::chrono::seconds(30)) == std::future_status::ready);
  a.signal(SIGSTOP);
  // a's lease (4 s) runs out and the frozen session is ended after 4 s idle:
  // b rescues the job within a few seconds of both.
  const long taken =
      wait_count(url, "SELECT count(*) FROM jobs WHERE status = 'running' AND lease_owner = 'b'", 1,
                 std::chrono::seconds(20));
  a.signal(SIGCONT);
  release = true;
  frozen.join();
  CHECK(ended_by_server);
  REQUIRE_MESSAGE(taken == 1, "no node rescued the stopped node's job in 20 s");
  CHECK(body_of(b.client()->Get("/api/v1/health"))["status"] == "ok");
}

// Sweeps across nodes: each node's solves are its otoc_sweep_points_finished_total
// (a point solved twice, on one node or two, counts twice); the database's
// sweep_points.node says who stored each point.
namespace {

json sweep_doc(int c2_count, int theta_count, int iterations, int horizon = 0) {
  json overrides = {{"solver", {{"iterations", iterations}}}};
  if (horizon) overrides["horizon"] = horizon;
  return {{"base", {{"preset", "fig4a"}, {"overrides", overrides}}},
          {"axes",
           {{{"path", "/objective/C2"}, {"logspace", {0.001, 1, c2_count}}},
            {{"path", "/game/theta"}, {"linspace", {0.3, 0.9, theta_count}}}}}};
}

std::string submit_sweep(httplib::Client& c, const json& doc) {
  auto r = post_json(c, "/api/v1/sweeps", doc);
  REQUIRE(r);
  REQUIRE_MESSAGE(r->status == 202, r->body);
  return json::parse(r->body)["id"].get<std::string>();
}

json wait_sweep(httplib::Client& c, const std::string& id, std::chrono::seconds timeout) {
  json s;
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    s = body_of(c.Get(("/api/v1/sweeps/" + id).c_str()));
    if (!s["finished_at"].is_null()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  return s;
}

long points_solved(httplib::Client& c) {
  auto r = c.Get("/api/v1/metrics");
  REQUIRE(r);
  const std::string name = "\notoc_sweep_points_finished_total ";
  const auto at = r->body.find(name);
  REQUIRE(at != std::string::npos);
  return std::stol(r->body.substr(at + name.size()));
}

std::map<std::string, long> stored_by_node(const std::string& url, const std::string& id) {
  std::map<std::string, long> out;
  for (const auto& row : pg::query(url,
                                   "SELECT coalesce(node, ''), count(*) FROM sweep_points"
                                   " WHERE sweep_id = '" +
                                       id + "' GROUP BY 1"))
    out[row[0]] = std::stol(row[1]);
  return out;
}

// Every point of the sweep has exactly one row.
void check_each_point_once(const std::string& url, const std::string& id, int points) {
  CHECK(scalar(url, "SELECT count(*) FROM sweep_points WHERE sweep_id = '" + id + "'") ==
        std::to_string(points));
  CHECK(scalar(url, "SELECT count(*) FROM generate_series(0, " + std::to_string(points - 1) +
                        ") i WHERE NOT EXISTS (SELECT 1 FROM sweep_points p WHERE p.sweep_id = '" +
                        id + "' AND p.idx = i)") == "0");
  CHECK(scalar(url, "SELECT count(*) FROM sweep_chunks WHERE sweep_id = '" + id +
                        "' AND state <> 'done'") == "0");
}

}  // namespace

TEST_CASE(
    "cluster: a 200-point sweep submitted to one node is solved by both, each point once, and "
    "either node answers for it") {
  const std::string url = pg::fresh_database();
  TempDir root;
  const std::vector<std::string> args = {"--workers", "1", "--lease-seconds", "5"};
  Node a(root.path, url, "a", args), b(root.path, url, "b", args);
  auto ca = a.client(), cb = b.client();
  const std::string id = submit_sweep(*ca, sweep_doc(20, 10, 2, 20));
  json end = wait_sweep(*cb, id, std::chrono::seconds(60));
  CHECK(end["status"] == "succeeded");
  CHECK(end["counts"]["succeeded"] == 200);
  CHECK(end["progress"]["done"] == 200);
  check_each_point_once(url, id, 200);
  const auto by_node = stored_by_node(url, id);
  MESSAGE("points stored by node: a " << (by_node.count("a") ? by_node.at("a") : 0) << ", b "
                                      << (by_node.count("b") ? by_node.at("b") : 0));
  CHECK(by_node.count("a"));
  CHECK(by_node.count("b"));
  CHECK(by_node.size() == 2);
  // Solved once: no node solved a point another node (or it) solved too.
  const long sa = points_solved(*ca), sb = points_solved(*cb);
  CHECK(sa > 0);
  CHECK(sb > 0);
  CHECK(sa + sb == 200);
  // Both nodes answer with every node's points.
  CHECK(body_of(ca->Get(("/api/v1/sweeps/" + id).c_str()))["counts"] == end["counts"]);
  json table = body_of(ca->Get(("/api/v1/sweeps/" + id + "/points?columns=index,J").c_str()));
  REQUIRE(table["columns"]["index"].size() == 200);
  for (int i = 0; i < 200; ++i) CHECK(table["columns"]["index"][i] == i);
  json point = body_of(cb->Get(("/api/v1/sweeps/" + id + "/points/199").c_str()));
  CHECK(point["status"] == "succeeded");
  CHECK(point["summary"]["J"] == table["columns"]["J"][199]);
  CHECK(cb->Get(("/api/v1/sweeps/" + id + "/points/199/result").c_str())->status == 200);
  // The event stream on the node that did not take the sweep ends with `done`.
  auto events = cb->Get(("/api/v1/sweeps/" + id + "/events").c_str());
  REQUIRE(events);
  CHECK(events->body.find("event: done") != std::string::npos);
  // Deleted on the other node: gone for both.
  CHECK(cb->Delete(("/api/v1/sweeps/" + id).c_str())->status == 204);
  CHECK(ca->Get(("/api/v1/sweeps/" + id).c_str())->status == 404);
  CHECK(scalar(url, "SELECT count(*) FROM sweep_points WHERE sweep_id = '" + id + "'") == "0");
}

TEST_CASE(
    "cluster: a node killed with kill -9 mid-sweep: its chunks are rescued after their lease and "
    "the sweep completes with every point stored exactly once") {
  const std::string url = pg::fresh_database();
  TempDir root;
  const std::vector<std::string> args = {"--workers", "1"};  // a lease of 2 s
  auto a = std::make_unique<Node>(root.path, url, "a", args);
  Node b(root.path, url, "b", args);
  const std::string id = submit_sweep(*b.client(), sweep_doc(20, 10, 20));
  // Mid-sweep: a has stored points and holds a chunk.
  const std::string held_by_a =
      "SELECT count(*) FROM sweep_chunks WHERE state = 'running' AND"
      " lease_owner = 'a' AND succeeded + failed < hi - lo";
  wait_count(url, "SELECT count(*) FROM sweep_points WHERE node = 'a'", 1,
             std::chrono::seconds(30));
  REQUIRE(wait_count(url, held_by_a, 1, std::chrono::seconds(30)) >= 1);
  a->kill9();
  const auto orphaned =
      pg::query(url, "SELECT lo FROM sweep_chunks WHERE state = 'running' AND lease_owner = 'a'");
  REQUIRE_MESSAGE(!orphaned.empty(), "a's chunk ended before the kill: make the points slower");
  CHECK(scalar(url, "SELECT count(*) FROM sweeps WHERE finished_ms IS NULL") == "1");

  // b alone solves the rest (some 150 points), at whatever pace its share
  // of a loaded machine allows.
  wait_moving(url, "SELECT count(*) FROM sweeps WHERE finished_ms IS NOT NULL", 1,
              "SELECT count(*) FROM sweep_points", std::chrono::seconds(30));
  json end = wait_sweep(*b.client(), id, std::chrono::seconds(10));
  CHECK(end["status"] == "succeeded");
  CHECK(end["counts"]["succeeded"] == 200);
  check_each_point_once(url, id, 200);
  // a's chunks were run again by b, which skipped what a had stored.
  for (const auto& row : orphaned) {
    CAPTURE(row[0]);
    CHECK(scalar(url, "SELECT attempts FROM sweep_chunks WHERE sweep_id = '" + id +
                          "' AND lo = " + row[0]) == "2");
  }
  const auto by_node = stored_by_node(url, id);
  CHECK(by_node.count("a"));
  CHECK(by_node.at("b") + (by_node.count("a") ? by_node.at("a") : 0) == 200);
}

TEST_CASE(
    "cluster: a node started while a sweep runs takes queued chunks and solves no point that was "
    "claimed or stored before it") {
  const std::string url = pg::fresh_database();
  TempDir root;
  const std::vector<std::string> args = {"--workers", "1", "--lease-seconds", "5"};
  Node a(root.path, url, "a", args);
  const std::string id = submit_sweep(*a.client(), sweep_doc(20, 10, 20));
  REQUIRE(wait_moving(url, "SELECT count(*) FROM sweep_points", 20,
                      "SELECT count(*) FROM sweep_points", std::chrono::seconds(60)) >= 20);
  Node b(root.path, url, "b", args);
  wait_moving(url, "SELECT count(*) FROM sweeps WHERE finished_ms IS NOT NULL", 1,
              "SELECT count(*) FROM sweep_points", std::chrono::seconds(30));
  json end = wait_sweep(*b.client(), id, std::chrono::seconds(10));
  CHECK(end["status"] == "succeeded");
  check_each_point_once(url, id, 200);
  const long sa = points_solved(*a.client()), sb = points_solved(*b.client());
  MESSAGE("points solved: a " << sa << ", b " << sb);
  CHECK(sb > 0);
  CHECK(sa + sb == 200);  // the late node re-ran nothing
}

TEST_CASE(
    "cluster: a running sweep point of 10^6 intervals stops on SIGTERM, on a lost chunk lease "
    "and on DELETE, and another node resumes it") {
  const std::string url = pg::fresh_database();
  TempDir root;
  // One point of 10^6 intervals and a thousand iterations: minutes of solving.
  const json doc = {
      {"base",
       {{"preset", "fig4a"}, {"overrides", {{"solver", {{"dt", 5e-5}, {"iterations", 1000}}}}}}},
      {"axes", {{{"path", "/game/theta"}, {"values", {0.5}}}}}};
  const auto held_by = [&](const std::string& node) {
    return "SELECT count(*) FROM sweep_chunks WHERE state = 'running' AND lease_owner = '" + node +
           "'";
  };
  const std::vector<std::string> args = {"--workers", "1", "--shutdown-grace", "0"};
  std::string id;
  {
    Node a(root.path, url, "a", args);
    id = submit_sweep(*a.client(), doc);
    REQUIRE(wait_count(url, held_by("a"), 1, std::chrono::seconds(30)) == 1);
    REQUIRE_MESSAGE(test::wait_cpu(a.server_pid(), 2.0, std::chrono::seconds(120)),
                    "a's point did not get 2 s of CPU within 120 s");  // into its solve
    const auto t0 = Clock::now();
    const double cpu0 = test::cpu_seconds(a.server_pid());
    double cpu = 0;
    CHECK(a.terminate(std::chrono::seconds(30), &cpu) == 0);
    const double took = std::chrono::duration<double>(Clock::now() - t0).count();
    MESSAGE("a exited " << took << " s after SIGTERM with the point running, using " << cpu - cpu0
                        << " s of CPU meanwhile");
    // The point stops within a pass (milliseconds of CPU); the exit adds
    // leaving the cluster. Without the stop it runs for minutes. The CPU
    // used after SIGTERM does not depend on the load (NaN in a container);
    // the wall clock is held to the bound the service promises.
    CHECK_MESSAGE(!(cpu - cpu0 >= 0.3),
                  "a went on working for " << cpu - cpu0 << " s of CPU after SIGTERM");
    CHECK_MESSAGE(took < 5.0, "a did not exit within 5 s of SIGTERM with the point running");
    // Released at exit, not left to its lease: queued again, nothing stored.
    CHECK(scalar(url, "SELECT state FROM sweep_chunks WHERE sweep_id = '" + id + "'") == "queued");
  }
  CHECK(scalar(url, "SELECT count(*) FROM sweep_points") == "0");
  // b resumes the point; stopped past its lease (2 s), c rescues the chunk,
  // and b's point stops once b hears its lease is gone.
  Node b(root.path, url, "b", args);
  REQUIRE(wait_count(url, held_by("b"), 1, std::chrono::seconds(30)) == 1);
  b.signal(SIGSTOP);
  Node c(root.path, url, "c", args);
  REQUIRE(wait_count(url, held_by("c"), 1, std::chrono::seconds(30)) == 1);
  b.signal(SIGCONT);
  const auto resumed = Clock::now();
  bool stopped = false;
  const std::string line = "point 0 stopped after";
  while (!stopped && Clock::now() - resumed < std::chrono::seconds(60)) {
    std::ifstream log(root.path / "b.log");
    const std::string text((std::istreambuf_iterator<char>(log)), {});
    stopped = text.find(line) != std::string::npos;
    if (!stopped) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const double lost_after = std::chrono::duration<double>(Clock::now() - resumed).count();
  MESSAGE("b's point stopped " << lost_after << " s after b resumed");
  CHECK_MESSAGE(stopped, "b's point did not stop within 60 s of b's resuming");
  // A heartbeat (every third of the lease) and one pass of the solver: a
  // bound on the code where the scheduler runs it, on the scheduler's share
  // when more runs than there are cores.
  if (!test::oversubscribed()) CHECK(lost_after < 3.0);
  // DELETE on b stops c's point.
  const auto t0 = Clock::now();
  auto del = b.client()->Delete(("/api/v1/sweeps/" + id).c_str());
  REQUIRE(del);
  CHECK(del->status == 200);
  json end = wait_sweep(*c.client(), id, std::chrono::seconds(30));
  const double took = std::chrono::duration<double>(Clock::now() - t0).count();
  MESSAGE("c's point stopped " << took << " s after DELETE on b");
  CHECK(end["status"] == "cancelled");
  CHECK(took < 2.0);  // the cancel's NOTIFY, a pass, the chunk's last write
  CHECK(scalar(url, "SELECT count(*) FROM sweep_points") == "0");
}

TEST_CASE(
    "cluster: a reconnect to another node after the end gets done unless it saw done, then "
    "204") {
  const std::string url = pg::fresh_database();
  TempDir root;
  Node a(root.path, url, "a", {"--workers", "1"});
  Node b(root.path, url, "b", {"--role", "api"});  // never runs, never followed the job
  auto ca = a.client(), cb = b.client();
  const std::string id = submit(*ca, quick_spec("fig4a", 4));
  REQUIRE(wait_job(*ca, id, is_finished)["status"] == "succeeded");
  const std::string path = "/api/v1/jobs/" + id + "/events";
  auto reconnect = [&](httplib::Client& c, const std::string& last_id) {
    auto res = c.Get(path.c_str(), {{"Last-Event-ID", last_id}});
    REQUIRE(res);
    return std::make_pair(res->status, res->body);
  };
  // On the node that ran it: the events after 3 (status 1, iterations 2..6), then done.
  const auto [on_a, text_a] = reconnect(*ca, "3");
  CHECK(on_a == 200);
  CHECK(text_a.find("id: 4\n") != std::string::npos);
  CHECK(text_a.find("event: done\nid: done\n") != std::string::npos);
  // On a node whose numbering is not a's (here: none at all), a client that
  // saw event 3 on a, and not done, still gets done.
  const auto [on_b, text_b] = reconnect(*cb, "3");
  CHECK(on_b == 200);
  CHECK(text_b.find("event: done\nid: done\n") != std::string::npos);
  // One that saw done is told to stop wherever it reconnects.
  CHECK(reconnect(*cb, "done").first == 204);
  CHECK(reconnect(*ca, "done").first == 204);
}

TEST_CASE("cluster: a sweep cancelled on one node stops its points on every node") {
  const std::string url = pg::fresh_database();
  TempDir root;
  const std::vector<std::string> args = {"--workers", "1", "--lease-seconds", "5"};
  Node a(root.path, url, "a", args), b(root.path, url, "b", args);
  // 2,000 points of 50 iterations, in chunks of 50: a chunk left running
  // would solve tens of points more after the cancel.
  const std::string id = submit_sweep(*a.client(), sweep_doc(50, 40, 50));
  for (const char* node : {"a", "b"})
    REQUIRE(wait_count(url,
                       std::string("SELECT count(*) FROM sweep_points WHERE node = '") + node + "'",
                       1, std::chrono::seconds(60)) >= 1);
  auto del = b.client()->Delete(("/api/v1/sweeps/" + id).c_str());
  REQUIRE(del);
  CHECK(del->status == 200);
  // Counted as each node solves them: what is stored lags (a chunk's
  // points are written at most every second, and the writes queue behind
  // a loaded database).
  const long at_cancel = points_solved(*a.client()) + points_solved(*b.client());
  json end = wait_sweep(*a.client(), id, std::chrono::seconds(60));
  CHECK(end["status"] == "cancelled");
  CHECK(scalar(url, "SELECT count(*) FROM sweep_chunks WHERE state IN ('queued', 'running')") ==
        "0");
  const long solved = points_solved(*a.client()) + points_solved(*b.client());
  const long stored = std::stol(scalar(url, "SELECT count(*) FROM sweep_points"));
  // b's chunk stops at the cancel, a's once it hears of it (a NOTIFY): a
  // solves no more than the points that end within that moment. A chunk
  // left running would solve tens more.
  MESSAGE("points solved when the cancel had been answered " << at_cancel << ", at the end "
                                                             << solved << "; stored " << stored);
  CHECK(solved - at_cancel <= 10);
  CHECK(stored == solved);
  CHECK(end["counts"]["succeeded"].get<long>() + end["counts"]["failed"].get<long>() == stored);
  CHECK(end["counts"]["cancelled"].get<long>() == 2000 - stored);
  CHECK(end["counts"]["running"] == 0);
  CHECK(end["counts"]["queued"] == 0);
}

TEST_CASE(
    "cluster: a sweep chunk claimed more often than --max-attempts allows has its points without "
    "a row stored failed as lost, unsolved, and the sweep's other chunks solved") {
  const std::string url = pg::fresh_database();
  TempDir root;
  // An api node stores the sweep: four chunks of one point, none claimed yet.
  Node api(root.path, url, "api", {"--role", "api"});
  const std::string id = submit_sweep(*api.client(), sweep_doc(2, 2, 2));
  REQUIRE(scalar(url, "SELECT count(*) FROM sweep_chunks WHERE sweep_id = '" + id +
                          "' AND state = 'queued'") == "4");
  // As if nodes had died holding them: chunk 0 three times, chunk 1 twice.
  pg::query(url, "UPDATE sweep_chunks SET attempts = 3 WHERE lo = 0");
  pg::query(url, "UPDATE sweep_chunks SET attempts = 2 WHERE lo = 1");
  Node worker(root.path, url, "w", {"--role", "worker", "--workers", "1", "--max-attempts", "3"});
  auto c = api.client();
  json end = wait_sweep(*c, id, std::chrono::seconds(60));
  CHECK(end["status"] == "succeeded");
  CHECK(end["counts"]["succeeded"] == 3);
  CHECK(end["counts"]["failed"] == 1);
  json lost = body_of(c->Get(("/api/v1/sweeps/" + id + "/points/0").c_str()));
  CHECK(lost["status"] == "failed");
  const std::string error = lost["summary"].value("error", "");
  CHECK(error.rfind("lost: ", 0) == 0);
  CHECK(error.find("3 attempt(s) (--max-attempts)") != std::string::npos);
  CHECK(body_of(c->Get(("/api/v1/sweeps/" + id + "/points/1").c_str()))["status"] == "succeeded");
  check_each_point_once(url, id, 4);
  CHECK(points_solved(*worker.client()) == 3);  // point 0 was not solved again
}

TEST_CASE(
    "cluster: a node paused past its chunk's lease writes none of that chunk's points once "
    "another node has claimed it") {
  const std::string url = pg::fresh_database();
  TempDir root;
  const std::vector<std::string> args = {"--workers", "1", "--lease-seconds", "4"};
  Node a(root.path, url, "a", args);
  // 2,000 points in chunks of 50: a's chunk outlasts the pause.
  const std::string id = submit_sweep(*a.client(), sweep_doc(50, 40, 20));
  REQUIRE(wait_count(url, "SELECT count(*) FROM sweep_points WHERE node = 'a'", 1,
                     std::chrono::seconds(30)) >= 1);
  Node b(root.path, url, "b", args);
  // The chunk a holds now, and what a had stored of it: a stopped between
  // one chunk's end and the next claim holds none, and is let go on.
  std::vector<std::vector<std::string>> held;
  for (int tries = 0; held.empty() && tries < 50; ++tries) {
    a.signal(SIGSTOP);
    held = pg::query(url,
                     "SELECT lo, hi FROM sweep_chunks WHERE state = 'running' AND"
                     " lease_owner = 'a' ORDER BY lo LIMIT 1");
    if (held.empty()) {
      a.signal(SIGCONT);
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  REQUIRE_MESSAGE(held.size() == 1, "a held no chunk whenever it was stopped");
  const std::string in_chunk =
      "sweep_id = '" + id + "' AND idx >= " + held[0][0] + " AND idx < " + held[0][1];
  const std::string by_a = "SELECT count(*) FROM sweep_points WHERE node = 'a' AND " + in_chunk;
  const std::string before = scalar(url, by_a);
  // b takes the chunk once its lease is out and b's own chunk is all
  // taken (its one worker takes the oldest chunk it holds first): however
  // long that takes on a loaded machine, as long as b stores points.
  const long taken = wait_moving(url,
                                 "SELECT count(*) FROM sweep_chunks WHERE sweep_id = '" + id +
                                     "' AND lo = " + held[0][0] + " AND lease_owner = 'b'",
                                 1, "SELECT count(*) FROM sweep_points WHERE node = 'b'",
                                 std::chrono::seconds(30));
  a.signal(SIGCONT);
  REQUIRE(taken == 1);
  // b ends the chunk; a, resumed, finds its lease gone at its next write.
  CHECK(wait_moving(url,
                    "SELECT count(*) FROM sweep_chunks WHERE sweep_id = '" + id +
                        "' AND lo = " + held[0][0] + " AND state = 'done'",
                    1, "SELECT count(*) FROM sweep_points", std::chrono::seconds(30)) == 1);
  CHECK(scalar(url, by_a) == before);
  CHECK(scalar(url, "SELECT count(*) FROM sweep_points WHERE " + in_chunk) ==
        std::to_string(std::stol(held[0][1]) - std::stol(held[0][0])));
  CHECK(body_of(a.client()->Get("/api/v1/health"))["status"] == "ok");
  CHECK(a.client()->Delete(("/api/v1/sweeps/" + id).c_str())->status == 200);
}

TEST_CASE(
    "cluster: PostgreSQL restarted, then stopped for 3 s, under three nodes and a stream of "
    "submissions: 503 with Retry-After while it is down, every acknowledged job succeeds once, "
    "no lease is lost, and the nodes listen and heartbeat again without a restart of their own") {
  test::pg::Cluster db;  // a cluster of its own: restarted and stopped here
  const std::string url = db.url();
  TempDir root;
  std::vector<std::unique_ptr<Node>> nodes;
  for (const char* name : {"n0", "n1", "n2"})
    nodes.push_back(
        std::make_unique<Node>(root.path, url, name, std::vector<std::string>{"--workers", "1"}));

  // Round-robin: each thread posts to its node, a job of about two seconds
  // now and then (running across the outages), quick ones between.
  struct Answer {
    int status = 0;  // 0: no answer
    std::string id, retry_after, type;
    double seconds = 0;
  };
  std::mutex mu;
  std::vector<Answer> answers;
  std::atomic<bool> stop{false};
  std::vector<std::thread> submitters;
  for (int n = 0; n < 3; ++n)
    submitters.emplace_back([&, n] {
      auto c = nodes[n]->client();
      for (int i = 0; !stop; ++i) {
        const json spec =
            i % 20 == 0
                ? json{{"preset", "fig2a"},
                       {"overrides",
                        {{"horizon", 3000 + n * 100 + i}, {"solver", {{"iterations", 12}}}}}}
                : quick_spec("fig4a", 1);
        const auto t0 = Clock::now();
        auto r = c->Post("/api/v1/jobs", spec.dump(), "application/json");
        Answer a;
        a.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
        if (r) {
          a.status = r->status;
          a.retry_after = r->get_header_value("Retry-After");
          json body = json::parse(r->body, nullptr, false);
          if (r->status == 202) a.id = body.value("id", "");
          if (body.is_object()) a.type = body.value("type", "");
        }
        {
          std::lock_guard lock(mu);
          answers.push_back(a);
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
    });
  REQUIRE(wait_count(url, "SELECT count(*) FROM jobs WHERE status = 'running'", 1,
                     std::chrono::seconds(20)) >= 1);
  std::this_thread::sleep_for(std::chrono::seconds(1));
  db.restart();  // pg_ctl restart -m fast: every connection of every node is cut
  std::this_thread::sleep_for(std::chrono::seconds(2));

  const std::string some_job = scalar(url, "SELECT min(id) FROM jobs WHERE status = 'succeeded'");
  db.stop();
  // While it is down: reads too are a 503 with Retry-After, soon.
  for (auto& node : nodes) {
    auto c = node->client();
    const auto t0 = Clock::now();
    auto r = c->Get(("/api/v1/jobs/" + some_job).c_str());
    REQUIRE(r);
    CHECK(r->status == 503);
    CHECK(r->get_header_value("Retry-After") != "");
    CHECK(Clock::now() - t0 < std::chrono::seconds(10));
    auto health = c->Get("/api/v1/health");
    REQUIRE(health);
    CHECK(health->status == 503);
  }
  std::this_thread::sleep_for(std::chrono::seconds(2));  // about 3 s down in all
  db.start();
  std::this_thread::sleep_for(std::chrono::seconds(3));
  stop = true;
  for (auto& t : submitters) t.join();

  std::set<std::string> acknowledged;
  int refused = 0;
  for (const auto& a : answers) {
    CAPTURE(a.status);
    CAPTURE(a.type);
    // Accepted, or refused for now: never a 500, never no answer (a crash
    // or a hang past the client's 20 s).
    CHECK((a.status == 202 || a.status == 503));
    CHECK(a.seconds < 15);
    if (a.status == 202) acknowledged.insert(a.id);
    if (a.status == 503) {
      ++refused;
      CHECK(a.retry_after != "");
      CHECK(a.type == "urn:otoc:problem:store-unavailable");
    }
  }
  MESSAGE(answers.size() << " submissions: " << acknowledged.size() << " accepted, " << refused
                         << " refused while the database was down");
  CHECK(refused >= 1);
  CHECK(acknowledged.size() >= 30);

  // Every job the database has (the acknowledged ones and perhaps some whose
  // answer was lost with the connection) ends, succeeded.
  // However slowly a loaded machine runs them: the wait gives up after 120 s
  // in which no run started or ended (a 2 s job takes a minute at nice 10
  // behind a load of 40).
  CHECK(wait_moving(
            url, "SELECT count(*) FROM jobs WHERE status IN ('succeeded', 'failed', 'cancelled')",
            std::stol(scalar(url, "SELECT count(*) FROM jobs")),
            "SELECT count(*) + count(ended_at) FROM job_runs",
            std::chrono::seconds(120)) == std::stol(scalar(url, "SELECT count(*) FROM jobs")));
  MESSAGE("unfinished (id, status, node, attempts): " << pg::query(
              url,
              "SELECT coalesce(string_agg(id || ' ' || status || ' ' ||"
              " coalesce(lease_owner, '-') || ' ' || attempts, ', '), '') FROM jobs"
              " WHERE status NOT IN ('succeeded', 'failed', 'cancelled')")[0][0]);
  std::set<std::string> succeeded;
  for (const auto& row : pg::query(url, "SELECT id FROM jobs WHERE status = 'succeeded'"))
    succeeded.insert(row[0]);
  for (const auto& id : acknowledged) {
    CAPTURE(id);
    CHECK(succeeded.count(id) == 1);
  }
  CHECK(scalar(url, "SELECT count(*) FROM jobs WHERE status <> 'succeeded'") == "0");
  // Exactly one successful run each, no two runs of a job at once, and no
  // lease lost: every node lived, so no run expired.
  CHECK(scalar(url,
               "SELECT count(*) FROM (SELECT job_id FROM job_runs WHERE outcome = 'succeeded'"
               " GROUP BY job_id HAVING count(*) <> 1) x") == "0");
  CHECK(scalar(url,
               "SELECT count(*) FROM job_runs a JOIN job_runs b ON a.job_id = b.job_id AND"
               " a.lease_token < b.lease_token"
               " WHERE a.ended_at IS NULL OR b.started_at < a.ended_at") == "0");
  CHECK(scalar(url,
               "SELECT coalesce(string_agg(DISTINCT outcome, ','), '') FROM job_runs"
               " WHERE outcome <> 'succeeded'") == "");
  CHECK(scalar(url, "SELECT count(*) FROM jobs WHERE attempts <> 1") == "0");

  // Heartbeats resumed: every node is live, as every other node sees it.
  for (auto& node : nodes) {
    json listed = body_of(node->client()->Get("/api/v1/nodes"));
    std::set<std::string> live;
    for (const auto& n : listed["nodes"]) live.insert(n["id"].get<std::string>());
    CHECK(live == std::set<std::string>{"n0", "n1", "n2"});
  }
  // Each node's LISTEN connection is back (the last statement of a
  // listener's session is its LISTEN; a node that did not reconnect has none)...
  CHECK(scalar(url,
               "SELECT count(*) FROM pg_stat_activity WHERE datname = current_database()"
               " AND query ILIKE 'LISTEN%'") == "3");
  // ... and wakes workers: a job is claimed well within the 1.5 s poll (a
  // starvation bound: six idle workers polling apart would often be that
  // quick too, so the LISTEN sessions above are what tells a listener lost).
  for (int i = 0; i < 8; ++i) {
    auto c = nodes[i % 3]->client();
    const std::string id = submit(*c, quick_spec("fig4a", 1));
    wait_job(*c, id, is_finished);
    const double ms = std::stod(
        scalar(url,
               "SELECT extract(epoch FROM r.started_at) * 1000 - j.created_ms FROM job_runs r"
               " JOIN jobs j ON j.id = r.job_id WHERE j.id = '" +
                   id + "'"));
    CAPTURE(i);
    CHECK(ms < 1000);
  }
}

TEST_CASE(
    "cluster: PostgreSQL down past a lease and back, with every node reaching it only after a "
    "lease past its start: the node running a job keeps it, renewed within the grace") {
  test::pg::Cluster db;  // a cluster of its own: stopped and started here
  const std::string url = db.url();
  TempDir root;
  const std::vector<std::string> args = {"--workers", "1", "--lease-seconds", "4"};
  Node a(root.path, url, "a", args);
  json spec = slow_spec();
  spec["overrides"]["solver"]["iterations"] = 240;  // outlives the outage and the pauses
  const std::string id = submit(*a.client(), spec);
  REQUIRE(wait_count(url,
                     "SELECT count(*) FROM jobs WHERE status = 'running' AND lease_owner = 'a'", 1,
                     std::chrono::seconds(20)) == 1);
  Node b(root.path, url, "b", args);
  REQUIRE(wait_count(url, "SELECT count(*) FROM nodes WHERE id = 'b'", 1,
                     std::chrono::seconds(20)) == 1);

  // Down for more than a's lease (4 s) past its last renewal...
  const auto down = Clock::now();
  db.stop();
  std::this_thread::sleep_for(std::chrono::seconds(5));
  // ... and back, but out of the nodes' reach (as when a loaded postmaster
  // takes seconds to accept connections) until a lease after it started.
  a.signal(SIGSTOP);
  b.signal(SIGSTOP);
  db.start();
  const std::string lease_before_start = scalar(
      url, "SELECT lease_until < pg_postmaster_start_time() FROM jobs WHERE id = '" + id + "'");
  while (scalar(url, "SELECT clock_timestamp() > pg_postmaster_start_time() + interval '4.5 s'") !=
         "t")
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  MESSAGE("database unreachable for " << std::chrono::duration<double>(Clock::now() - down).count()
                                      << " s");
  REQUIRE_MESSAGE(lease_before_start == "t", "a's lease outlived the outage: nothing to rescue");

  // b comes back first: its heartbeat, then at once its rescue, which finds
  // a's lease expired past a lease from the start. (A second more lets a
  // loaded machine run that rescue; a, back within the grace, renews.)
  const std::string b_back = scalar(url, "SELECT clock_timestamp()");
  b.signal(SIGCONT);
  REQUIRE(wait_count(url,
                     "SELECT count(*) FROM nodes WHERE id = 'b' AND"
                     " heartbeat_at >= pg_postmaster_start_time()",
                     1, std::chrono::seconds(20)) == 1);
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const std::string owner =
      scalar(url, "SELECT coalesce(lease_owner, '-') FROM jobs WHERE id = '" + id + "'");
  a.signal(SIGCONT);
  CHECK_MESSAGE(owner == "a", "b rescued the job of a live node that could not reach the database");

  // a renews within the grace and still holds the job after it (a lease
  // from b's return): its one run, never expired.
  CHECK(wait_count(url,
                   "SELECT count(*) FROM jobs WHERE id = '" + id +
                       "' AND lease_owner = 'a' AND lease_until > clock_timestamp()",
                   1, std::chrono::seconds(20)) == 1);
  while (scalar(url, "SELECT clock_timestamp() > '" + b_back + "'::timestamptz + interval '5 s'") !=
         "t")
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const std::string runs =
      "SELECT string_agg(node || ':' || coalesce(outcome, 'open'), ','"
      " ORDER BY attempt) FROM job_runs WHERE job_id = '" +
      id + "'";
  CHECK(scalar(url, runs) == "a:open");
  CHECK(scalar(url, "SELECT lease_owner FROM jobs WHERE id = '" + id + "'") == "a");
  REQUIRE(a.client()->Delete(("/api/v1/jobs/" + id).c_str())->status == 202);
  CHECK(wait_job(*a.client(), id, is_finished, std::chrono::seconds(30))["status"] == "cancelled");
  CHECK(scalar(url, runs) == "a:cancelled");
}
