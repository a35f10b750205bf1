// The queue primitives for nodes sharing one PostgreSQL database
// (pg_queue.hpp), below the engine's interface (test_engine.cpp has its
// contract): claims never hand one job out twice, heartbeats keep a
// lease, an expired lease is rescued (queued again, failed after the last
// attempt), and a node that lost its lease cannot write the job's end.
#include <doctest/doctest.h>

#include <atomic>
#include <mutex>
#include <set>
#include <thread>

#include "otoc/codec/codec.hpp"
#include "otoc/codec/presets.hpp"
#include "pg_engine.hpp"
#include "pg_queue.hpp"
#include "pg_support.hpp"
#include "pg_sweeps.hpp"

using namespace otoc;
using namespace otoc::server;

namespace {

JobRecord queued_job(int i) {
  JobRecord r;
  r.id = "03" + std::string(4 - std::to_string(i).size(), '0') + std::to_string(i);
  r.problem = ProblemKind::propaganda;
  r.request = R"({"preset":"fig4a"})";
  r.spec = R"({"preset":"fig4a"})";
  r.created_ms = 1'700'000'000'000 + i;
  return r;
}

// A fresh database with `n` queued jobs (written through the engine, which
// also migrates it).
std::string queue_of(int n) {
  const std::string url = test::pg::fresh_database();
  auto engine = open_pg_engine(url, {});
  for (int i = 0; i < n; ++i) REQUIRE_FALSE(engine->insert_job(queued_job(i)).full);
  return url;
}

// Lets a lease run out without waiting for it.
void expire(const std::string& url, const std::string& id) {
  test::pg::query(url,
                  "UPDATE jobs SET lease_until = clock_timestamp() - interval '1 second'"
                  " WHERE id = '" +
                      id + "'");
}

const std::string kLost = R"({"type":"solver-error","detail":"lost"})";

// A sweep stored with chunks of one point each; its document is never read
// here, only its chunks' claims and leases matter.
void insert_chunked_sweep(pqxx::connection& c, const std::string& id, std::size_t points) {
  SweepRecord s;
  s.id = id;
  s.request = s.document = "{}";
  s.created_ms = 1'700'000'000'000;
  s.points = points;
  pg::insert_sweep(c, s, 1);
}

// Lets every chunk's lease run out without waiting for it.
void expire_chunks(const std::string& url) {
  test::pg::query(url,
                  "UPDATE sweep_chunks SET lease_until = clock_timestamp() - interval '1 second'");
}

// A node's heartbeat for the runs of `tokens` (as PgCluster's): the ids renewed.
std::vector<std::string> heartbeat(pqxx::connection& c, const std::string& node,
                                   const std::vector<std::int64_t>& tokens) {
  pqxx::work tx(c);
  std::vector<std::string> ids;
  for (const auto& held : pg::renew_leases(tx, node, 30, tokens)) ids.push_back(held.id);
  tx.commit();
  return ids;
}

}  // namespace

TEST_CASE("postgres: concurrent claims hand each queued job to exactly one node, oldest first") {
  const int jobs = 60;
  const std::string url = queue_of(jobs);
  std::mutex mu;
  std::multiset<std::string> claimed;
  std::vector<std::thread> nodes;
  for (int n = 0; n < 4; ++n)
    nodes.emplace_back([&, n] {
      pqxx::connection c(url);
      while (auto got = pg::claim(c, "node-" + std::to_string(n), 30, 1)) {
        std::lock_guard lock(mu);
        claimed.insert(got->id);
        CHECK(got->attempts == 1);
      }
    });
  for (auto& t : nodes) t.join();
  CHECK(claimed.size() == jobs);
  CHECK(std::set<std::string>(claimed.begin(), claimed.end()).size() == jobs);  // none twice
  CHECK(test::pg::query(url,
                        "SELECT count(*) FROM jobs WHERE status = 'running'"
                        " AND lease_owner LIKE 'node-%' AND lease_until > now()")[0][0] ==
        std::to_string(jobs));
  pqxx::connection c(url);
  CHECK_FALSE(pg::claim(c, "late", 30, 1));  // nothing left

  const std::string url2 = queue_of(3);
  pqxx::connection c2(url2);
  CHECK(pg::claim(c2, "a", 30, 1)->id == queued_job(0).id);
  CHECK(pg::claim(c2, "a", 30, 1)->id == queued_job(1).id);
}

TEST_CASE("postgres: a lost lease is rescued, and its old owner's write is fenced off") {
  const std::string url = queue_of(2);
  pqxx::connection c(url);
  const pg::Claim first = *pg::claim(c, "node-a", 30, 1);
  const pg::Claim other = *pg::claim(c, "node-b", 30, 1);

  // Live leases are left alone; heartbeats renew only the node's own.
  auto none = pg::rescue(c, 3, kLost, 2);
  CHECK(none.ran);
  CHECK(none.requeued.empty());
  expire(url, first.id);
  // Another node's token renews nothing of it.
  CHECK(heartbeat(c, "node-b", {other.token, first.token}) == std::vector<std::string>{other.id});
  expire(url, other.id);
  // Renewed before the rescue: kept.
  CHECK(heartbeat(c, "node-b", {other.token}) == std::vector<std::string>{other.id});

  auto rescued = pg::rescue(c, 3, kLost, 2);
  CHECK(rescued.requeued == std::vector<std::string>{first.id});
  CHECK(rescued.failed.empty());

  // Claimed again by node-c: one attempt more and a new token.
  const pg::Claim again = *pg::claim(c, "node-c", 30, 3);
  CHECK(again.id == first.id);
  CHECK(again.attempts == 2);
  CHECK(again.token != first.token);
  CHECK(heartbeat(c, "node-a", {first.token}).empty());  // node-a no longer holds it

  JobRecord end = queued_job(0);
  end.status = JobStatus::succeeded;
  end.finished_ms = 4;
  CHECK_FALSE(pg::finish_fenced(c, end, first.token, R"({"by":"a"})"));  // the stale owner
  CHECK(pg::finish_fenced(c, end, again.token, R"({"by":"c"})"));
  CHECK_FALSE(pg::finish_fenced(c, end, again.token, R"({"by":"c again"})"));  // ended once
  auto rows = test::pg::query(
      url, "SELECT status, result, lease_owner FROM jobs WHERE id = '" + first.id + "'");
  CHECK(rows[0][0] == "succeeded");
  CHECK(rows[0][1] == R"({"by":"c"})");
  CHECK(rows[0][2] == "");
}

TEST_CASE(
    "postgres: a heartbeat renews only the leases whose tokens the node's workers hold, so a "
    "claim nobody runs expires and is rescued") {
  const std::string url = queue_of(2);
  pqxx::connection c(url);
  const pg::Claim run = *pg::claim(c, "node-a", 30, 1);
  // Claimed by node-a too, but its worker never heard of it (the claim's
  // commit was in doubt): no token of a worker.
  const pg::Claim orphan = *pg::claim(c, "node-a", 30, 1);
  expire(url, run.id);
  expire(url, orphan.id);
  CHECK(heartbeat(c, "node-a", {run.token}) == std::vector<std::string>{run.id});
  CHECK(pg::rescue(c, 3, kLost, 2).requeued == std::vector<std::string>{orphan.id});
  CHECK(heartbeat(c, "node-a", {}).empty());
}

TEST_CASE(
    "postgres: a heartbeat renews only the sweep chunks whose tokens the node's sweep service "
    "holds, so a chunk claim nobody solves expires and is queued again") {
  const std::string url = queue_of(0);
  pqxx::connection c(url);
  insert_chunked_sweep(c, "0400", 2);
  const SweepChunk held = *pg::claim_chunk(c, "node-a", 30, 1);
  // Claimed by node-a too, but its sweep service never heard of it (the
  // claim's commit was in doubt): no token of a chunk it holds.
  const SweepChunk orphan = *pg::claim_chunk(c, "node-a", 30, 1);
  REQUIRE(held.lo != orphan.lo);
  const auto renew = [&](const std::string& node, const std::vector<std::int64_t>& tokens) {
    pqxx::work tx(c);
    pg::renew_chunks(tx, node, 30, tokens);
    tx.commit();
  };
  const auto state = [&](const SweepChunk& k) {
    return test::pg::query(
        url, "SELECT state, lease_token FROM sweep_chunks WHERE lo = " + std::to_string(k.lo))[0];
  };
  expire_chunks(url);
  renew("node-b", {orphan.token});  // another node's heartbeat renews nothing of node-a's
  renew("node-a", {held.token});
  CHECK(pg::rescue_chunks(c) == 1);
  CHECK(state(held) == std::vector<std::string>{"running", std::to_string(held.token)});
  CHECK(state(orphan) == std::vector<std::string>{"queued", ""});
  // A heartbeat without the token lets the held one run out too.
  expire_chunks(url);
  renew("node-a", {});
  CHECK(pg::rescue_chunks(c) == 1);
  CHECK(state(held) == std::vector<std::string>{"queued", ""});
}

TEST_CASE(
    "postgres: a sweep chunk's attempts count its claims whose lease ran out, not a release by "
    "a node shutting down") {
  const std::string url = queue_of(0);
  pqxx::connection c(url);
  insert_chunked_sweep(c, "0401", 1);
  SweepChunk k = *pg::claim_chunk(c, "node-a", 30, 1);
  CHECK(k.attempts == 1);
  CHECK(pg::write_chunk(c, "node-a", k, {}, ChunkEnd::release, 2).held);
  k = *pg::claim_chunk(c, "node-b", 30, 3);
  CHECK(k.attempts == 1);
  expire_chunks(url);
  CHECK(pg::rescue_chunks(c) == 1);
  k = *pg::claim_chunk(c, "node-c", 30, 4);
  CHECK(k.attempts == 2);
  CHECK(k.todo == std::vector<std::size_t>{0});
}

TEST_CASE("postgres: after its last attempt a lost job fails, and one node rescues at a time") {
  const std::string url = queue_of(1);
  pqxx::connection c(url);
  const std::string id = queued_job(0).id;
  for (int attempt = 1; attempt <= 3; ++attempt) {
    auto got = pg::claim(c, "node", 30, 1);
    REQUIRE(got);
    CHECK(got->attempts == attempt);
    expire(url, id);
    auto rescued = pg::rescue(c, 3, kLost, 9);
    if (attempt < 3) {
      CHECK(rescued.requeued == std::vector<std::string>{id});
    } else {
      CHECK(rescued.requeued.empty());
      CHECK(rescued.failed == std::vector<std::string>{id});
    }
  }
  auto rows = test::pg::query(url, "SELECT status, error, finished_ms FROM jobs");
  CHECK(rows[0][0] == "failed");
  CHECK(rows[0][1] == kLost);
  CHECK(rows[0][2] == "9");
  // The engine reads the failed job back.
  auto failed = open_pg_engine(url, {})->job(id);
  REQUIRE(failed);
  CHECK(failed->record.status == JobStatus::failed);
  CHECK(failed->record.attempts == 3);

  // While another node holds the housekeeping lock, a rescue does nothing.
  pqxx::connection holder(url);
  pqxx::work hold(holder);
  hold.exec_params("SELECT pg_advisory_xact_lock($1)", pg::kHousekeepingLock);
  CHECK_FALSE(pg::rescue(c, 3, kLost, 10).ran);
  hold.abort();
  CHECK(pg::rescue(c, 3, kLost, 10).ran);
}

TEST_CASE(
    "postgres: an express claim takes the oldest job within its work, and a lease whose node "
    "has not heartbeated since PostgreSQL started waits out the grace, one that has does not") {
  const std::string url = queue_of(6);
  // Work: unknown (NULL, queued before the column), long, short, shorter.
  test::pg::query(url, "UPDATE jobs SET work = 1e9 WHERE id = '" + queued_job(1).id + "'");
  test::pg::query(url, "UPDATE jobs SET work = 100 WHERE id = '" + queued_job(2).id + "'");
  test::pg::query(url, "UPDATE jobs SET work = 50 WHERE id = '" + queued_job(3).id + "'");
  pqxx::connection c(url);
  // The oldest of the two within the work, not the shortest; then the other.
  CHECK(pg::claim(c, "n", 30, 1, 1000)->id == queued_job(2).id);
  CHECK(pg::claim(c, "n", 30, 1, 1000)->id == queued_job(3).id);
  CHECK_FALSE(pg::claim(c, "n", 30, 1, 1000));  // neither the long nor the unknown one
  const pg::Claim any = *pg::claim(c, "n", 30, 1);
  CHECK(any.id == queued_job(0).id);
  CHECK(any.record.status == JobStatus::running);
  CHECK(any.record.attempts == 1);

  // A lease run out "while the database was down" (its node, "n", has no
  // heartbeat since PostgreSQL started): within a grace longer than this
  // server has been up, nobody rescues it; without one, at once.
  expire(url, any.id);
  auto held = pg::rescue(c, 3, kLost, 2, 1e9);
  CHECK(held.ran);
  CHECK(held.requeued.empty());
  CHECK(pg::rescue(c, 3, kLost, 2, 0).requeued == std::vector<std::string>{any.id});

  // The same for a node last heard before the start; a node heard since
  // then renewed all it holds, so its expired lease goes at once, grace or not.
  test::pg::query(url,
                  "INSERT INTO nodes (id, role, workers, lease_seconds, heartbeat_at) VALUES"
                  " ('before', 'worker', 1, 30, pg_postmaster_start_time() - interval '1 s'),"
                  " ('since', 'worker', 1, 30, clock_timestamp())");
  const pg::Claim before = *pg::claim(c, "before", 30, 1);
  const pg::Claim since = *pg::claim(c, "since", 30, 1);
  expire(url, before.id);
  expire(url, since.id);
  CHECK(pg::rescue(c, 3, kLost, 2, 1e9).requeued == std::vector<std::string>{since.id});
  CHECK(pg::rescue(c, 3, kLost, 2, 0).requeued == std::vector<std::string>{before.id});
  // Sweep chunks alike.
  insert_chunked_sweep(c, "s", 2);
  const auto b = pg::claim_chunk(c, "before", 30, 1);
  const auto n = pg::claim_chunk(c, "since", 30, 1);
  REQUIRE(b);
  REQUIRE(n);
  expire_chunks(url);
  CHECK(pg::rescue_chunks(c, 1e9) == 1);
  CHECK(test::pg::query(
            url, "SELECT count(*) FROM sweep_chunks WHERE lease_owner = 'before'")[0][0] == "1");
  CHECK(pg::rescue_chunks(c, 0) == 1);
}
