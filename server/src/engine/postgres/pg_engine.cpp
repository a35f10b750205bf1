// The engine on PostgreSQL: the queue primitives of pg_queue.cpp and
// pg_sweeps.cpp, the nodes table, reads of any job and sweep, and this
// node's own threads: a heartbeat that renews the leases of what it holds
// (and hears of cancels and lost leases), housekeeping (rescue of expired
// leases, retention) on one node at a time, and a LISTEN connection that
// wakes idle workers when work is queued anywhere. Calls run on a small
// pool of connections; submissions go through the group commit (pg_writer).
#include "pg_engine.hpp"

#include <unistd.h>

#include <condition_variable>
#include <cstring>
#include <thread>

#include <spdlog/spdlog.h>
#include <pqxx/pqxx>

#include "idempotency.hpp"
#include "pg_pool.hpp"
#include "pg_queue.hpp"
#include "pg_schema.hpp"
#include "pg_sweeps.hpp"
#include "pg_writer.hpp"

namespace otoc::server {

namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

std::int64_t wall_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// The job columns, then whether a cancel was asked and who runs it.
const std::string& job_select() {
  static const std::string s = std::string("SELECT ") + kJobColumns +
                               ", cancel_requested, coalesce(lease_owner, '') FROM jobs";
  return s;
}

EngineJob engine_job(const pqxx::row& row) {
  return {job_from_row(pg::Columns{row}), row[kJobColumnCount].as<bool>(),
          row[kJobColumnCount + 1].as<std::string>()};
}

// A failed idempotent insert: the key's unique constraint, not the connection.
bool duplicate_key(const StoreError& e) {
  return std::string(e.what()).find("idempotency_key") != std::string::npos;
}

// Hands a LISTEN connection's notifications to the engine's callback.
class Receiver final : public pqxx::notification_receiver {
 public:
  using Notified = std::function<void(const std::string&, const std::string&)>;
  Receiver(pqxx::connection_base& c, const std::string& channel, const Notified& on)
      : pqxx::notification_receiver(c, channel), on_(on) {}
  void operator()(const std::string& payload, int) override { on_(channel(), payload); }

 private:
  const Notified& on_;
};

class PgEngine final : public Engine {
 public:
  PgEngine(const std::string& url, NodeOptions options)
      : url_(pg::with_session_timeouts(pg::with_connect_timeout(url), options.lease_seconds)),
        where_(redact_database_url(url)),
        options_(std::move(options)),
        pool_(url_, where_, 8, 1000ms) {
    std::unique_ptr<pqxx::connection> c;
    try {
      c = std::make_unique<pqxx::connection>(url_);
    } catch (const std::exception& e) {
      throw StoreError("cannot connect to the PostgreSQL database " + where_ + ": " + e.what());
    }
    pg::migrate(*c, where_);
    writer_ = std::make_unique<pg::Writer>(url_, where_);
  }
  ~PgEngine() override { stop(); }

  const NodeOptions& node() const override { return options_; }
  const char* store_name() const override { return "postgresql"; }
  void start() override;
  void stop() override;

  bool healthy() override {
    try {
      return run(kReadWait, [](pqxx::connection& c) {
        pqxx::read_transaction tx(c);
        return tx.exec1("SELECT 1")[0].as<int>() == 1;
      });
    } catch (const std::exception&) {
      return false;
    }
  }
  std::vector<NodeRow> nodes() override;

  Admitted<JobRecord> insert_job(const JobRecord&) override;
  std::optional<EngineJob> job(const std::string& id) override {
    return run(kReadWait, [&](pqxx::connection& c) -> std::optional<EngineJob> {
      c.prepare("otoc_job_by_id", job_select() + " WHERE id = $1");  // every status read
      pqxx::read_transaction tx(c);
      auto rows = tx.exec_prepared("otoc_job_by_id", id);
      if (rows.empty()) return std::nullopt;
      return engine_job(rows[0]);
    });
  }
  std::vector<EngineJob> jobs(const std::set<JobStatus>&, std::size_t limit,
                              const std::string& cursor) override;
  std::optional<StoredResult> result(const std::string& id) override;
  std::size_t queued() override { return queued(0); }
  std::optional<Claimed> claim(double max_work) override;
  bool finish(const JobRecord&, const StoredResult&, std::int64_t token) override;
  bool requeue(const std::string& id, std::int64_t token) override {
    held(runs_, token, false);
    return run(3000ms, [&](pqxx::connection& c) { return pg::requeue_fenced(c, id, token); });
  }
  Removal cancel_or_delete(const std::string& id, EngineJob& out) override;
  bool annotate(const std::string& id, const JobAnnotation&, EngineJob& out) override;

  Admitted<SweepRecord> insert_sweep(const SweepRecord&) override;
  std::optional<EngineSweep> sweep(const std::string& id) override { return one_sweep("id", id); }
  std::vector<EngineSweep> sweeps(const std::set<JobStatus>&, std::size_t limit,
                                  const std::string& cursor) override;
  std::map<JobStatus, std::size_t> sweep_counts() override;
  std::size_t queued_points() override;
  std::optional<PointRecord> sweep_point(const std::string& id, std::size_t index) override;
  std::vector<PointRecord> sweep_points(const std::string& id) override;
  std::optional<std::string> point_result(const std::string& id, std::size_t index) override;
  std::int64_t point_bytes(const std::string& id) override;
  std::optional<SweepChunk> claim_chunk() override;
  void write_chunk(const SweepChunk&, std::vector<ChunkPoint>, ChunkEnd, ChunkWritten) override;
  Removal cancel_or_delete_sweep(const std::string& id, EngineSweep& out) override {
    auto what = run(kRequestWait, [&](pqxx::connection& c) {
      return pg::cancel_or_delete_sweep(c, id, wall_ms());
    });
    if (what == Removal::cancelled)
      if (auto s = sweep(id)) out = std::move(*s);
    return what;
  }

  void relay(const std::string& channel, const std::vector<std::string>& payloads) override;
  void forget(std::int64_t token) override {
    held(runs_, token, false);
    held(chunks_, token, false);
  }

 private:
  static constexpr std::chrono::milliseconds kReadWait = 1000ms, kRequestWait = 2000ms,
                                             kWorkerWait = std::chrono::minutes(5);

  // f(connection) on a pooled connection; transient errors retried until `wait`.
  template <typename F>
  auto run(std::chrono::milliseconds wait, F f) -> decltype(f(std::declval<pqxx::connection&>())) {
    return pool_.with_connection(Clock::now() + wait, std::move(f));
  }
  std::size_t queued(std::size_t at_most);
  std::optional<EngineJob> job_by_key(const std::string& key) {
    return run(kReadWait, [&](pqxx::connection& c) -> std::optional<EngineJob> {
      pqxx::read_transaction tx(c);
      auto rows = tx.exec_params(job_select() + " WHERE idempotency_key = $1", key);
      if (rows.empty()) return std::nullopt;
      return engine_job(rows[0]);
    });
  }
  // The sweep whose `column` is `value`.
  std::optional<EngineSweep> one_sweep(const char* column, const std::string& value) {
    return run(kReadWait, [&](pqxx::connection& c) -> std::optional<EngineSweep> {
      pqxx::read_transaction tx(c);
      auto found =
          pg::select_sweeps(tx, std::string("WHERE s.") + column + " = " + tx.quote(value));
      if (found.empty()) return std::nullopt;
      return std::move(found[0]);
    });
  }
  // --queue-size against the database's queue: false when full; else a
  // place is held until admitted() says whether it was committed.
  bool admit();
  void admitted(bool committed);
  // The leases this node's heartbeat renews: what its workers hold.
  void held(std::set<std::int64_t>& set, std::int64_t token, bool holds) {
    std::lock_guard lock(mu_);
    holds ? void(set.insert(token)) : void(set.erase(token));
  }
  void heartbeat_loop();
  bool beat();  // false: the database did not answer
  void housekeeping(const RetentionPolicy&);
  void listen_loop();

  const std::string url_, where_;
  const NodeOptions options_;
  pg::Pool pool_;
  std::unique_ptr<pg::Writer> writer_;

  std::mutex mu_;
  std::condition_variable cv_;  // stop_ set
  bool stop_ = false, started_ = false;
  std::set<std::int64_t> runs_, chunks_;  // lease tokens held
  // Runs whose end is being written: their leases are renewed until it is
  // (the write may wait out an outage), and never called lost.
  std::set<std::int64_t> ending_;
  std::vector<std::thread> threads_;  // heartbeat and housekeeping, LISTEN
  // admit(): the database's queue as last counted, this node's submissions
  // accepted since and being committed now.
  std::mutex admit_mu_;
  bool admit_counting_ = false;
  Clock::time_point admit_counted_at_{};
  std::size_t admit_queued_ = 0, admit_accepted_ = 0, admit_committing_ = 0;
};

void PgEngine::start() {
  run(kWorkerWait, [&](pqxx::connection& c) {
    pqxx::work tx(c);
    tx.exec_params(
        "INSERT INTO nodes (id, role, workers, lease_seconds) VALUES ($1, $2, $3, $4)"
        " ON CONFLICT (id) DO UPDATE SET role = excluded.role, workers = excluded.workers,"
        " lease_seconds = excluded.lease_seconds, started_at = clock_timestamp(),"
        " heartbeat_at = clock_timestamp()",
        options_.node_id, options_.role, options_.workers, options_.lease_seconds);
    tx.commit();
    return 0;
  });
  spdlog::info("cluster: node {} ({}, {} worker(s), lease {} s)", options_.node_id, options_.role,
               options_.workers, options_.lease_seconds);
  started_ = true;
  threads_.emplace_back([this] { heartbeat_loop(); });
  threads_.emplace_back([this] { listen_loop(); });  // wake-ups, cancels, others' events
}

void PgEngine::stop() {
  {
    std::lock_guard lock(mu_);
    if (stop_) return;
    stop_ = true;
  }
  cv_.notify_all();
  for (auto& t : threads_) t.join();
  threads_.clear();
  writer_.reset();  // what is queued is written (or times out) first
  if (!started_) return;
  try {
    run(1000ms, [&](pqxx::connection& c) {
      pqxx::work tx(c);
      tx.exec_params("DELETE FROM nodes WHERE id = $1", options_.node_id);
      tx.commit();
      return 0;
    });
    spdlog::info("shutdown: node {} left the cluster", options_.node_id);
  } catch (const std::exception& e) {
    spdlog::warn("cluster: cannot remove node {} from the nodes table: {}", options_.node_id,
                 e.what());
  }
}

std::vector<NodeRow> PgEngine::nodes() {
  return run(kReadWait, [&](pqxx::connection& c) {
    pqxx::read_transaction tx(c);
    // Live: a heartbeat within its lease (a node renews every third of it).
    auto rows = tx.exec(
        "SELECT n.id, n.role, n.workers, n.lease_seconds,"
        " (extract(epoch FROM n.started_at) * 1000)::bigint,"
        " (extract(epoch FROM n.heartbeat_at) * 1000)::bigint,"
        " (SELECT count(*) FROM jobs j WHERE j.status = 'running' AND j.lease_owner = n.id)"
        " FROM nodes n"
        " WHERE n.heartbeat_at + make_interval(secs => n.lease_seconds) > clock_timestamp()"
        " ORDER BY n.id");
    std::vector<NodeRow> out;
    for (const auto& row : rows)
      out.push_back({row[0].as<std::string>(), row[1].as<std::string>(), row[2].as<int>(),
                     row[3].as<double>(), row[4].as<std::int64_t>(), row[5].as<std::int64_t>(),
                     row[6].as<std::int64_t>(), row[0].as<std::string>() == options_.node_id});
    return out;
  });
}

// The key's unique constraint decides across nodes; a read first spares the
// common replay a failed insert.
Admitted<JobRecord> PgEngine::insert_job(const JobRecord& r) {
  const std::string& key = r.idempotency_key;
  if (!key.empty())
    if (auto earlier = job_by_key(key)) return {false, std::move(earlier->record)};
  if (!admit()) {  // a racing first request may have filled it: it answers then
    if (auto earlier = key.empty() ? std::nullopt : job_by_key(key))
      return {false, std::move(earlier->record)};
    return {true, std::nullopt};
  }
  try {
    writer_->insert(r, kRequestWait);  // durable (and NOTIFYs the workers) before it returns
  } catch (const StoreUnavailable&) {
    admitted(false);
    throw;
  } catch (const StoreError& e) {
    admitted(false);
    if (key.empty() || !duplicate_key(e)) throw;
    if (auto earlier = job_by_key(key)) return {false, std::move(earlier->record)};
    throw key_first_failed();
  } catch (...) {
    admitted(false);
    throw;
  }
  admitted(true);
  return {};
}

// Without a count per submission: the count is read at most every 100 ms
// (by the submission that finds it stale), and this node adds what it
// accepted since and what it is committing now. Other nodes' submissions
// since the last count are not seen, so the bound may be passed by what
// they accept within 100 ms; a node alone keeps it exactly.
bool PgEngine::admit() {
  const std::size_t limit = options_.queue_size;
  std::unique_lock lock(admit_mu_);
  if (!admit_counting_ && Clock::now() - admit_counted_at_ >= 100ms) {
    admit_counting_ = true;
    const std::size_t accepted = admit_accepted_;
    lock.unlock();
    std::size_t queued = 0;
    try {
      queued = this->queued(limit);  // counts at most `limit` index entries
    } catch (...) {
      lock.lock();
      admit_counting_ = false;
      throw;  // the database is unreachable: a 503, as the insert's would be
    }
    lock.lock();
    admit_counting_ = false;
    admit_queued_ = queued;
    // Accepted meanwhile may be in the count too: counted twice until the
    // next count, erring on the side of a full queue.
    admit_accepted_ -= accepted;
    admit_counted_at_ = Clock::now();
  }
  if (admit_queued_ + admit_accepted_ + admit_committing_ >= limit) return false;
  ++admit_committing_;
  return true;
}

void PgEngine::admitted(bool committed) {
  std::lock_guard lock(admit_mu_);
  --admit_committing_;
  if (committed) ++admit_accepted_;
}

std::vector<EngineJob> PgEngine::jobs(const std::set<JobStatus>& statuses, std::size_t limit,
                                      const std::string& cursor) {
  std::string names = "{";
  for (JobStatus s : statuses) names += (names.size() > 1 ? "," : "") + std::string(name(s));
  names += "}";
  return run(kReadWait, [&](pqxx::connection& c) {
    pqxx::read_transaction tx(c);
    auto rows = tx.exec_params(job_select() +
                                   " WHERE ($1 = '' OR id < $1) AND (cardinality($2::text[]) = 0"
                                   " OR status = ANY($2::text[])) ORDER BY id DESC LIMIT $3",
                               cursor, names, static_cast<std::int64_t>(limit));
    std::vector<EngineJob> out;
    for (const auto& row : rows) out.push_back(engine_job(row));
    return out;
  });
}

std::optional<StoredResult> PgEngine::result(const std::string& id) {
  return run(kReadWait, [&](pqxx::connection& c) -> std::optional<StoredResult> {
    pqxx::read_transaction tx(c);
    auto rows = tx.exec_params(
        "SELECT coalesce(result, ''), coalesce(solution, ''), control FROM jobs"
        " WHERE id = $1 AND (result IS NOT NULL OR solution IS NOT NULL)",
        id);
    if (rows.empty()) return std::nullopt;
    StoredResult out{rows[0][0].as<std::string>(), rows[0][1].as<std::string>(), {}};
    if (!rows[0][2].is_null()) {
      const pqxx::binarystring bytes(rows[0][2]);
      out.u.resize(bytes.size() / sizeof(double));
      if (!out.u.empty()) std::memcpy(out.u.data(), bytes.data(), out.u.size() * sizeof(double));
    }
    return out;
  });
}

std::size_t PgEngine::queued(std::size_t at_most) {
  return run(kReadWait, [&](pqxx::connection& c) {
    pqxx::read_transaction tx(c);
    // On the partial index jobs_queued; the limit bounds the scan.
    return tx
        .exec_params1(
            "SELECT count(*) FROM (SELECT 1 FROM jobs WHERE status = 'queued'"
            " LIMIT nullif($1, 0)) q",
            static_cast<std::int64_t>(at_most))[0]
        .as<std::size_t>();
  });
}

std::optional<Claimed> PgEngine::claim(double max_work) {
  // One transaction: retried after a lost connection, it cannot leave behind
  // a claim nobody runs (but for a commit whose outcome is unknown; that
  // lease, which no heartbeat renews, expires).
  auto got = run(kRequestWait, [&](pqxx::connection& c) {
    return pg::claim(c, options_.node_id, options_.lease_seconds, wall_ms(), max_work);
  });
  if (!got) return std::nullopt;
  held(runs_, got->token, true);
  return Claimed{std::move(got->record), got->token, got->cancel_requested};
}

bool PgEngine::finish(const JobRecord& r, const StoredResult& stored, std::int64_t token) {
  held(runs_, token, false);  // ending: a heartbeat meanwhile does not call it lost
  held(ending_, token, true);
  struct Ended {
    PgEngine& e;
    std::int64_t token;
    ~Ended() { e.held(e.ending_, token, false); }
  } ended{*this, token};
  return run(kWorkerWait, [&](pqxx::connection& c) {
    try {
      return pg::finish_fenced(c, r, token, stored);
    } catch (const pqxx::in_doubt_error&) {
      // The commit's outcome is unknown: it holds if the run has ended.
      pqxx::read_transaction tx(c);
      return !tx.exec_params(
                    "SELECT 1 FROM job_runs WHERE lease_token = $1 AND"
                    " outcome IS NOT NULL AND outcome <> 'expired'",
                    token)
                  .empty();
    }
  });
}

Removal PgEngine::cancel_or_delete(const std::string& id, EngineJob& out) {
  return run(kRequestWait, [&](pqxx::connection& c) {
    pqxx::work tx(c);
    auto rows = tx.exec_params(job_select() + " WHERE id = $1 FOR UPDATE", id);
    if (rows.empty()) return Removal::missing;
    out = engine_job(rows[0]);
    Removal what;
    if (out.record.status == JobStatus::queued) {
      out.record.status = JobStatus::cancelled;
      out.record.finished_ms = wall_ms();
      tx.exec_params("UPDATE jobs SET status = 'cancelled', finished_ms = $2 WHERE id = $1", id,
                     out.record.finished_ms);
      what = Removal::cancelled;
    } else if (out.record.status == JobStatus::running) {
      out.cancel_requested = true;
      tx.exec_params("UPDATE jobs SET cancel_requested = true WHERE id = $1", id);
      tx.exec_params("SELECT pg_notify($1, $2)", std::string(pg::kCancelChannel), id);
      what = Removal::cancelling;
    } else {
      tx.exec_params("DELETE FROM jobs WHERE id = $1", id);
      what = Removal::deleted;
    }
    tx.commit();
    return what;
  });
}

bool PgEngine::annotate(const std::string& id, const JobAnnotation& a, EngineJob& out) {
  const std::string text = a.empty() ? "" : dump(to_json(a));
  return run(kRequestWait, [&](pqxx::connection& c) {
    pqxx::work tx(c);
    tx.exec_params("UPDATE jobs SET annotation = nullif($2, '') WHERE id = $1", id, text);
    auto rows = tx.exec_params(job_select() + " WHERE id = $1", id);
    tx.commit();
    if (rows.empty()) return false;
    out = engine_job(rows[0]);
    return true;
  });
}

Admitted<SweepRecord> PgEngine::insert_sweep(const SweepRecord& r) {
  const std::string& key = r.idempotency_key;
  if (!key.empty())
    if (auto earlier = one_sweep("idempotency_key", key)) return {false, earlier->record};
  if (options_.max_queued_points > 0 && queued_points() + r.points > options_.max_queued_points) {
    if (auto earlier = key.empty() ? std::nullopt : one_sweep("idempotency_key", key))
      return {false, earlier->record};
    return {true, std::nullopt};
  }
  try {
    run(kRequestWait, [&](pqxx::connection& c) {  // NOTIFYs every node's workers
      pg::insert_sweep(c, r, chunk_points(r.points));
      return 0;
    });
  } catch (const StoreUnavailable&) {
    throw;
  } catch (const StoreError& e) {
    if (key.empty() || !duplicate_key(e)) throw;
    if (auto earlier = one_sweep("idempotency_key", key)) return {false, earlier->record};
    throw key_first_failed();
  }
  return {};
}

std::vector<EngineSweep> PgEngine::sweeps(const std::set<JobStatus>& statuses, std::size_t limit,
                                          const std::string& cursor) {
  return run(kReadWait, [&](pqxx::connection& c) {
    pqxx::read_transaction tx(c);
    std::string where = "WHERE true";
    if (!cursor.empty()) where += " AND s.id < " + tx.quote(cursor);
    if (!statuses.empty()) {
      where += " AND s.status IN (";
      for (JobStatus st : statuses)
        where += std::string(where.back() == '(' ? "'" : ", '") + name(st) + "'";
      where += ")";
    }
    return pg::select_sweeps(tx, where, " ORDER BY s.id DESC LIMIT " + std::to_string(limit));
  });
}

std::map<JobStatus, std::size_t> PgEngine::sweep_counts() {
  return run(kReadWait, [&](pqxx::connection& c) {
    pqxx::read_transaction tx(c);
    std::map<JobStatus, std::size_t> out;
    for (JobStatus s : kJobStatuses) out[s] = 0;
    for (const auto& row : tx.exec("SELECT status, count(*) FROM sweeps GROUP BY status"))
      if (auto s = parse_job_status(row[0].as<std::string>())) out[*s] = row[1].as<std::size_t>();
    return out;
  });
}

std::size_t PgEngine::queued_points() {
  return run(kReadWait, [&](pqxx::connection& c) {
    pqxx::read_transaction tx(c);  // sweep_chunks_queued indexes exactly these rows
    return tx.exec1("SELECT COALESCE(sum(hi - lo), 0) FROM sweep_chunks WHERE state = 'queued'")[0]
        .as<std::size_t>();
  });
}

std::optional<PointRecord> PgEngine::sweep_point(const std::string& id, std::size_t index) {
  return run(kReadWait, [&](pqxx::connection& c) -> std::optional<PointRecord> {
    pqxx::read_transaction tx(c);
    auto rows =
        tx.exec_params("SELECT status, row FROM sweep_points WHERE sweep_id = $1 AND idx = $2", id,
                       static_cast<std::int64_t>(index));
    if (rows.empty()) return std::nullopt;
    return PointRecord{index, status_column(id, rows[0][0].as<std::string>()),
                       rows[0][1].as<std::string>()};
  });
}

std::vector<PointRecord> PgEngine::sweep_points(const std::string& id) {
  return run(kReadWait, [&](pqxx::connection& c) {
    pqxx::read_transaction tx(c);
    auto rows = tx.exec_params(
        "SELECT idx, status, row FROM sweep_points WHERE sweep_id = $1 ORDER BY idx", id);
    std::vector<PointRecord> out;
    out.reserve(rows.size());
    for (const auto& row : rows)
      out.push_back({static_cast<std::size_t>(row[0].as<std::int64_t>()),
                     status_column(id, row[1].as<std::string>()), row[2].as<std::string>()});
    return out;
  });
}

std::optional<std::string> PgEngine::point_result(const std::string& id, std::size_t index) {
  return run(kReadWait, [&](pqxx::connection& c) -> std::optional<std::string> {
    pqxx::read_transaction tx(c);
    auto rows = tx.exec_params(
        "SELECT result FROM sweep_points WHERE sweep_id = $1 AND idx = $2 AND result IS NOT NULL",
        id, static_cast<std::int64_t>(index));
    if (rows.empty()) return std::nullopt;
    return rows[0][0].as<std::string>();
  });
}

std::int64_t PgEngine::point_bytes(const std::string& id) {
  return run(kReadWait, [&](pqxx::connection& c) {
    pqxx::read_transaction tx(c);
    // As the SQLite store counts: characters of the texts, 8 for the index.
    return tx
        .exec_params1(
            "SELECT coalesce(sum(length(row) + coalesce(length(result), 0) + length(status) + 8"
            " + length(sweep_id)), 0)::bigint FROM sweep_points WHERE sweep_id = $1",
            id)[0]
        .as<std::int64_t>();
  });
}

std::optional<SweepChunk> PgEngine::claim_chunk() {
  auto k = run(kRequestWait, [&](pqxx::connection& c) {
    return pg::claim_chunk(c, options_.node_id, options_.lease_seconds, wall_ms());
  });
  if (!k) return k;
  held(chunks_, k->token, true);
  if (k->attempts > options_.max_attempts)
    k->lost_error = "lost: the nodes solving this point " + out_of_attempts(options_.max_attempts);
  return k;
}

void PgEngine::write_chunk(const SweepChunk& k, std::vector<ChunkPoint> points, ChunkEnd end,
                           ChunkWritten done) {
  ChunkWrite w;
  try {
    w = run(kWorkerWait, [&](pqxx::connection& c) {
      return pg::write_chunk(c, options_.node_id, k, points, end, wall_ms());
    });
  } catch (const std::exception& e) {
    // Its lease runs out and another node solves the points again.
    spdlog::error("sweep {}: cannot store points {}-{}: {}", k.sweep_id, k.lo, k.hi - 1, e.what());
  }
  if (end != ChunkEnd::none || !w.held) held(chunks_, k.token, false);
  done(w);
}

void PgEngine::relay(const std::string& channel, const std::vector<std::string>& payloads) {
  if (payloads.empty()) return;
  run(kReadWait, [&](pqxx::connection& c) {
    pqxx::work tx(c);
    std::string sql;
    for (const auto& p : payloads)
      sql += "SELECT pg_notify(" + tx.quote(channel) + ", " + tx.quote(p) + ");";
    tx.exec(sql);
    tx.commit();
    return 0;
  });
}

void PgEngine::heartbeat_loop() {
  // Rescue soon after a lease expires (a lost node's jobs wait at most a
  // tick beyond their lease); renew at a third of the lease, so that two
  // missed heartbeats still leave the lease standing.
  const double lease = options_.lease_seconds;
  const auto tick = std::chrono::milliseconds(std::clamp<long>(long(lease * 250), 100, 1000));
  const auto renew_every = std::chrono::milliseconds(long(lease * 1000 / 3));
  auto last_renew = Clock::now(), last_retention = Clock::time_point{};
  for (;;) {
    {
      std::unique_lock lock(mu_);
      if (cv_.wait_for(lock, tick, [&] { return stop_; })) return;
    }
    const auto now = Clock::now();
    // A failed heartbeat is tried again at the next tick, not a renewal
    // later: leases that ran out while the database was down are renewed
    // within their grace once it is back.
    if (now - last_renew >= renew_every && beat()) last_renew = now;
    // Retention every few seconds; the rescue every tick.
    RetentionPolicy retention;
    if (now - last_retention >= std::chrono::seconds(5)) {
      last_retention = now;
      retention = options_.retention;
    }
    housekeeping(retention);
  }
}

// Renews this node's row and the leases of what it holds; a lease it held
// before the heartbeat and no longer holds was rescued: its work stops.
bool PgEngine::beat() {
  std::vector<std::int64_t> runs, chunks, renew;
  {
    std::lock_guard lock(mu_);
    runs.assign(runs_.begin(), runs_.end());
    chunks.assign(chunks_.begin(), chunks_.end());
    renew = runs;
    renew.insert(renew.end(), ending_.begin(), ending_.end());
  }
  std::vector<pg::Held> renewed;
  std::vector<std::int64_t> kept;
  try {
    run(kRequestWait, [&](pqxx::connection& c) {
      pqxx::work tx(c);
      tx.exec_params("UPDATE nodes SET heartbeat_at = clock_timestamp() WHERE id = $1",
                     options_.node_id);
      renewed = pg::renew_leases(tx, options_.node_id, options_.lease_seconds, renew);
      kept = pg::renew_chunks(tx, options_.node_id, options_.lease_seconds, chunks);
      tx.commit();
      return 0;
    });
  } catch (const std::exception& e) {
    spdlog::warn("cluster: heartbeat failed: {}", e.what());
    return false;
  }
  std::set<std::int64_t> held_now(kept.begin(), kept.end());
  for (const auto& h : renewed) {
    held_now.insert(h.token);
    if (h.cancel_requested)  // a cancel whose NOTIFY was missed
      for (auto* l : listeners_) l->cancel_heard(h.id);
  }
  std::vector<std::int64_t> lost;
  {
    std::lock_guard lock(mu_);
    for (auto* set : {&runs_, &chunks_})
      for (auto t : set == &runs_ ? runs : chunks)
        if (!held_now.count(t) && set->erase(t)) lost.push_back(t);  // not ended meanwhile
  }
  for (auto t : lost)
    for (auto* l : listeners_) l->lease_lost(t);
  return true;
}

void PgEngine::housekeeping(const RetentionPolicy& retention) {
  const std::string lost_error = dump(to_json(JobError{
      JobErrorType::lost, "the node running it " + out_of_attempts(options_.max_attempts), {}}));
  try {
    run(kRequestWait, [&](pqxx::connection& c) {
      // A lease of grace after a restart of PostgreSQL, for the leases of
      // nodes not heard since: live nodes renew (every third of one, and at
      // the next tick after a failed heartbeat) before anyone rescues them.
      auto rescued =
          pg::rescue(c, options_.max_attempts, lost_error, wall_ms(), options_.lease_seconds);
      for (const auto& id : rescued.requeued)
        spdlog::warn("job {} re-queued: its node's lease expired", id);
      for (const auto& id : rescued.failed)
        spdlog::warn("job {} failed as lost: its node's lease expired on its last attempt", id);
      if (!rescued.ran) return 0;
      if (auto n = pg::rescue_chunks(c, options_.lease_seconds))
        spdlog::warn("{} sweep chunk(s) re-queued: their node's lease expired", n);
      if (!retention.enabled()) return 0;
      pqxx::work tx(c);
      if (!tx.exec_params1("SELECT pg_try_advisory_xact_lock($1)", pg::kHousekeepingLock)[0]
               .as<bool>())
        return 0;
      // As jobs_to_prune (retention.hpp): beyond the newest max_count
      // finished jobs (by id, creation), or finished before the cutoff.
      const std::int64_t cutoff =
          retention.max_age_s > 0
              ? wall_ms() - static_cast<std::int64_t>(retention.max_age_s * 1000)
              : 0;
      auto pruned = tx.exec_params(
          "DELETE FROM jobs WHERE id IN ("
          " SELECT id FROM (SELECT id, finished_ms,"
          "   row_number() OVER (ORDER BY id DESC) AS n FROM jobs"
          "   WHERE status IN ('succeeded', 'failed', 'cancelled')) f"
          " WHERE ($1 > 0 AND f.n > $1) OR f.finished_ms < $2)",
          static_cast<std::int64_t>(retention.max_count), cutoff);
      auto sweeps = pg::prune_sweeps(tx, static_cast<std::int64_t>(retention.max_count), cutoff);
      tx.commit();
      if (pruned.affected_rows() > 0)
        spdlog::info("retention: pruned {} finished job(s)", pruned.affected_rows());
      if (!sweeps.empty()) spdlog::info("retention: pruned {} finished sweep(s)", sweeps.size());
      return 0;
    });
  } catch (const std::exception& e) {
    spdlog::warn("cluster: housekeeping failed: {}", e.what());
  }
}

// Waits for notifications on its own connection (reconnecting when it is
// lost): work wakes the workers, cancels and relays go to the listeners.
void PgEngine::listen_loop() {
  const Receiver::Notified on = [this](const std::string& channel, const std::string& payload) {
    if (channel == pg::kWorkChannel) {
      wake();
    } else {
      for (auto* l : listeners_)
        channel == pg::kCancelChannel ? l->cancel_heard(payload) : l->relayed(channel, payload);
    }
  };
  std::unique_ptr<pqxx::connection> conn;
  std::vector<std::unique_ptr<Receiver>> receivers;
  for (;;) {
    {
      std::lock_guard lock(mu_);
      if (stop_) return;
    }
    try {
      if (!conn) {
        conn = std::make_unique<pqxx::connection>(url_);
        for (const char* channel :
             {pg::kWorkChannel, pg::kCancelChannel, kEventsChannel, kWatchChannel})
          receivers.push_back(std::make_unique<Receiver>(*conn, channel, on));
        wake();  // what was queued while this node did not listen
      }
      conn->await_notification(0, 500'000);
    } catch (const std::exception& e) {
      spdlog::warn("cluster: LISTEN connection lost ({}); reconnecting", e.what());
      receivers.clear();
      conn.reset();
      std::unique_lock lock(mu_);
      cv_.wait_for(lock, 500ms, [&] { return stop_; });
    }
  }
}

}  // namespace

std::string redact_database_url(const std::string& url) {
  const auto scheme = url.find("://");
  if (scheme == std::string::npos) return url;
  const auto at = url.find('@', scheme + 3);
  if (at == std::string::npos) return url;
  const auto colon = url.find(':', scheme + 3);
  if (colon == std::string::npos || colon > at) return url;
  return url.substr(0, colon + 1) + "***" + url.substr(at);
}

std::unique_ptr<Engine> open_pg_engine(const std::string& url, NodeOptions options) {
  return std::make_unique<PgEngine>(url, std::move(options));
}

}  // namespace otoc::server
