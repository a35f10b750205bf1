// The Cluster on PostgreSQL (cluster.hpp): the queue primitives of
// pg_queue.cpp, the nodes table, reads of any job, and LISTEN. Calls run on
// a small pool of connections of their own (the store's writer keeps its
// group commits); a transient error is retried with backoff on a new
// connection until the call's timeout, then StoreUnavailable.
#include <unistd.h>

#include <mutex>
#include <thread>

#include <spdlog/spdlog.h>
#include <pqxx/pqxx>

#include "cluster.hpp"
#include "pg_pool.hpp"
#include "pg_queue.hpp"
#include "pg_store.hpp"
#include "pg_sweeps.hpp"
#include "store.hpp"

namespace otoc::server {

namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

std::int64_t wall_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// The job columns, then whether a cancel was asked and who runs it.
const std::string& job_select() {
  static const std::string s = std::string("SELECT ") + pg::kJobColumns +
                               ", cancel_requested, coalesce(lease_owner, '') FROM jobs";
  return s;
}

ClusterJob cluster_job(const pqxx::row& row) {
  ClusterJob j;
  j.record = pg::job_from_row(row);
  j.cancel_requested = row[pg::kJobColumnCount].as<bool>();
  j.owner = row[pg::kJobColumnCount + 1].as<std::string>();
  return j;
}

// Wakes a listener: payloads it hears are its own.
class Receiver final : public pqxx::notification_receiver {
 public:
  Receiver(pqxx::connection_base& c, const std::string& channel, const Cluster::Notified*& on)
      : pqxx::notification_receiver(c, channel), on_(on) {}
  void operator()(const std::string& payload, int) override {
    if (on_) (*on_)(channel(), payload);
  }

 private:
  const Cluster::Notified*& on_;
};

class PgCluster final : public Cluster {
 public:
  PgCluster(const std::string& url, ClusterOptions options)
      : url_(pg::with_connect_timeout(url)),
        where_(redact_database_url(url)),
        options_(options),
        pool_(url_, where_, 8, std::chrono::milliseconds(1000)) {}

  ~PgCluster() override {
    receivers_.clear();
    listen_conn_.reset();
  }

  const ClusterOptions& options() const override { return options_; }

  void join() override {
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
  }

  void leave() override {
    try {
      run(std::chrono::milliseconds(1000), [&](pqxx::connection& c) {
        pqxx::work tx(c);
        tx.exec_params("DELETE FROM nodes WHERE id = $1", options_.node_id);
        tx.commit();
        return 0;
      });
    } catch (const std::exception& e) {
      spdlog::warn("cluster: cannot remove node {} from the nodes table: {}", options_.node_id,
                   e.what());
    }
  }

  Beat heartbeat(const std::vector<std::int64_t>& tokens,
                 const std::vector<std::int64_t>& chunk_tokens) override {
    return run(kRequestWait, [&](pqxx::connection& c) {
      pqxx::work tx(c);
      tx.exec_params("UPDATE nodes SET heartbeat_at = clock_timestamp() WHERE id = $1",
                     options_.node_id);
      Beat beat;
      beat.runs = pg::renew_leases(tx, options_.node_id, options_.lease_seconds, tokens);
      beat.chunks = pg::renew_chunks(tx, options_.node_id, options_.lease_seconds, chunk_tokens);
      tx.commit();
      return beat;
    });
  }

  Housekeeping housekeeping(const RetentionPolicy& retention) override {
    const std::string lost =
        dump(to_json(JobError{JobErrorType::lost, "the node running it " + out_of_attempts(), {}}));
    return run(kRequestWait, [&](pqxx::connection& c) {
      Housekeeping out;
      // A lease of grace after a restart of PostgreSQL: live nodes renew
      // their leases (every third of one) before anyone rescues them.
      auto rescued = pg::rescue(c, options_.max_attempts, lost, wall_ms(), options_.lease_seconds);
      out.ran = rescued.ran;
      out.requeued = std::move(rescued.requeued);
      out.failed = std::move(rescued.failed);
      if (out.ran) out.chunks_requeued = pg::rescue_chunks(c);
      if (!out.ran || !retention.enabled()) return out;
      pqxx::work tx(c);
      if (!tx.exec_params1("SELECT pg_try_advisory_xact_lock($1)", pg::kHousekeepingLock)[0]
               .as<bool>())
        return out;
      // As jobs_to_prune (retention.hpp): beyond the newest max_count
      // finished jobs (by id, creation), or finished before the cutoff.
      const std::int64_t cutoff =
          retention.max_age_s > 0
              ? wall_ms() - static_cast<std::int64_t>(retention.max_age_s * 1000)
              : 0;
      auto rows = tx.exec_params(
          "DELETE FROM jobs WHERE id IN ("
          " SELECT id FROM (SELECT id, finished_ms,"
          "   row_number() OVER (ORDER BY id DESC) AS n FROM jobs"
          "   WHERE status IN ('succeeded', 'failed', 'cancelled')) f"
          " WHERE ($1 > 0 AND f.n > $1) OR f.finished_ms < $2)"
          " RETURNING id",
          static_cast<std::int64_t>(retention.max_count), cutoff);
      out.pruned_sweeps =
          pg::prune_sweeps(tx, static_cast<std::int64_t>(retention.max_count), cutoff);
      tx.commit();
      for (const auto& row : rows) out.pruned.push_back(row[0].as<std::string>());
      return out;
    });
  }

  std::optional<Claimed> claim(double max_work) override {
    return run(kRequestWait, [&](pqxx::connection& c) -> std::optional<Claimed> {
      // One transaction: retried after a lost connection, it cannot leave
      // behind a claim nobody runs (but for a commit whose outcome is
      // unknown; that lease, which no heartbeat renews, expires).
      auto got = pg::claim(c, options_.node_id, options_.lease_seconds, wall_ms(), max_work);
      if (!got) return std::nullopt;
      return Claimed{std::move(got->record), got->token, got->cancel_requested};
    });
  }

  bool finish(const JobRecord& r, const StoredResult& stored, std::int64_t token) override {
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

  bool requeue(const std::string& id, std::int64_t token) override {
    return run(std::chrono::milliseconds(3000),
               [&](pqxx::connection& c) { return pg::requeue_fenced(c, id, token); });
  }

  std::optional<ClusterJob> job(const std::string& id) override {
    return run(kReadWait, [&](pqxx::connection& c) -> std::optional<ClusterJob> {
      c.prepare("otoc_job_by_id", job_select() + " WHERE id = $1");  // every status read
      pqxx::read_transaction tx(c);
      auto rows = tx.exec_prepared("otoc_job_by_id", id);
      if (rows.empty()) return std::nullopt;
      return cluster_job(rows[0]);
    });
  }

  std::optional<ClusterJob> job_by_key(const std::string& key) override {
    return one(" WHERE idempotency_key = $1", key);
  }

  std::vector<ClusterJob> jobs(const std::set<JobStatus>& statuses, std::size_t limit,
                               const std::string& cursor) override {
    std::string names = "{";
    for (JobStatus s : statuses) names += (names.size() > 1 ? "," : "") + std::string(name(s));
    names += "}";
    return run(kReadWait, [&](pqxx::connection& c) {
      pqxx::read_transaction tx(c);
      auto rows =
          tx.exec_params(job_select() +
                             " WHERE ($1 = '' OR id < $1) AND (cardinality($2::text[]) = 0 OR"
                             " status = ANY($2::text[])) ORDER BY id DESC LIMIT $3",
                         cursor, names, static_cast<std::int64_t>(limit));
      std::vector<ClusterJob> out;
      for (const auto& row : rows) out.push_back(cluster_job(row));
      return out;
    });
  }

  ClusterRemoval cancel_or_delete(const std::string& id, ClusterJob& out) override {
    return run(kRequestWait, [&](pqxx::connection& c) {
      pqxx::work tx(c);
      auto rows = tx.exec_params(job_select() + " WHERE id = $1 FOR UPDATE", id);
      if (rows.empty()) return ClusterRemoval::missing;
      out = cluster_job(rows[0]);
      const JobStatus status = out.record.status;
      ClusterRemoval what;
      if (status == JobStatus::queued) {
        out.record.status = JobStatus::cancelled;
        out.record.finished_ms = wall_ms();
        tx.exec_params("UPDATE jobs SET status = 'cancelled', finished_ms = $2 WHERE id = $1", id,
                       out.record.finished_ms);
        what = ClusterRemoval::cancelled;
      } else if (status == JobStatus::running) {
        out.cancel_requested = true;
        tx.exec_params("UPDATE jobs SET cancel_requested = true WHERE id = $1", id);
        tx.exec_params("SELECT pg_notify($1, $2)", std::string(kCancelChannel), id);
        what = ClusterRemoval::cancelling;
      } else {
        tx.exec_params("DELETE FROM jobs WHERE id = $1", id);
        what = ClusterRemoval::deleted;
      }
      tx.commit();
      return what;
    });
  }

  std::size_t queued(std::size_t at_most) override {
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

  json nodes() override {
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
      json out = json::array();
      for (const auto& row : rows)
        out.push_back({{"id", row[0].as<std::string>()},
                       {"role", row[1].as<std::string>()},
                       {"workers", row[2].as<int>()},
                       {"lease_seconds", row[3].as<double>()},
                       {"started_ms", row[4].as<std::int64_t>()},
                       {"heartbeat_ms", row[5].as<std::int64_t>()},
                       {"running", row[6].as<std::int64_t>()},
                       {"self", row[0].as<std::string>() == options_.node_id}});
      return out;
    });
  }

  void insert_sweep(const SweepRecord& r, std::size_t chunk_points) override {
    run(kRequestWait, [&](pqxx::connection& c) {
      pg::insert_sweep(c, r, chunk_points);
      return 0;
    });
  }

  std::optional<ClusterSweep> sweep(const std::string& id) override { return one_sweep("id", id); }

  std::optional<ClusterSweep> sweep_by_key(const std::string& key) override {
    return one_sweep("idempotency_key", key);
  }

  std::vector<ClusterSweep> sweeps(const std::set<JobStatus>& statuses, std::size_t limit,
                                   const std::string& cursor) override {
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

  std::map<JobStatus, std::size_t> sweep_counts() override {
    return run(kReadWait, [&](pqxx::connection& c) {
      pqxx::read_transaction tx(c);
      std::map<JobStatus, std::size_t> out;
      for (JobStatus s : kJobStatuses) out[s] = 0;
      for (const auto& row : tx.exec("SELECT status, count(*) FROM sweeps GROUP BY status"))
        if (auto s = parse_job_status(row[0].as<std::string>())) out[*s] = row[1].as<std::size_t>();
      return out;
    });
  }

  std::optional<PointRecord> sweep_point(const std::string& id, std::size_t index) override {
    return run(kReadWait, [&](pqxx::connection& c) -> std::optional<PointRecord> {
      pqxx::read_transaction tx(c);
      auto rows =
          tx.exec_params("SELECT status, row FROM sweep_points WHERE sweep_id = $1 AND idx = $2",
                         id, static_cast<std::int64_t>(index));
      if (rows.empty()) return std::nullopt;
      return PointRecord{index, pg::status_column(id, rows[0][0].as<std::string>()),
                         rows[0][1].as<std::string>()};
    });
  }

  std::optional<SweepChunk> claim_chunk() override {
    auto k = run(kRequestWait, [&](pqxx::connection& c) {
      return pg::claim_chunk(c, options_.node_id, options_.lease_seconds, wall_ms());
    });
    if (k && k->attempts > options_.max_attempts)
      k->lost_error = "lost: the nodes solving this point " + out_of_attempts();
    return k;
  }

  ChunkWrite write_chunk(const SweepChunk& k, const std::vector<ChunkPoint>& points,
                         ChunkEnd end) override {
    return run(kWorkerWait, [&](pqxx::connection& c) {
      return pg::write_chunk(c, options_.node_id, k, points, end, wall_ms());
    });
  }

  ClusterRemoval cancel_or_delete_sweep(const std::string& id, ClusterSweep& out) override {
    auto what = run(kRequestWait, [&](pqxx::connection& c) {
      return pg::cancel_or_delete_sweep(c, id, wall_ms());
    });
    if (what == ClusterRemoval::cancelled)
      if (auto s = sweep(id)) out = std::move(*s);
    return what;
  }

  void notify(const std::string& channel, const std::vector<std::string>& payloads) override {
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

  void listen(std::chrono::milliseconds wait, const Notified& on) override {
    try {
      if (!listen_conn_) {
        listen_conn_ = std::make_unique<pqxx::connection>(url_);
        receivers_.push_back(std::make_unique<Receiver>(*listen_conn_, kWorkChannel, notified_));
        receivers_.push_back(std::make_unique<Receiver>(*listen_conn_, kCancelChannel, notified_));
        receivers_.push_back(std::make_unique<Receiver>(*listen_conn_, kEventsChannel, notified_));
        receivers_.push_back(std::make_unique<Receiver>(*listen_conn_, kWatchChannel, notified_));
        // What was queued while this node did not listen.
        on(kWorkChannel, "");
      }
      notified_ = &on;
      const auto ms = wait.count();
      listen_conn_->await_notification(static_cast<long>(ms / 1000),
                                       static_cast<long>((ms % 1000) * 1000));
      notified_ = nullptr;
    } catch (const std::exception& e) {
      notified_ = nullptr;
      spdlog::warn("cluster: LISTEN connection lost ({}); reconnecting", e.what());
      receivers_.clear();
      listen_conn_.reset();
      std::this_thread::sleep_for(std::min(wait, std::chrono::milliseconds(500)));
    }
  }

 private:
  static constexpr std::chrono::milliseconds kReadWait{1000}, kRequestWait{2000},
      kWorkerWait{std::chrono::minutes(5)};

  // Why a job, or a sweep chunk's points, failed as lost: the end of its error.
  std::string out_of_attempts() const {
    return "stopped renewing its lease on each of its " + std::to_string(options_.max_attempts) +
           " attempt(s) (--max-attempts)";
  }

  template <typename... Args>
  std::optional<ClusterJob> one(const std::string& where, Args&&... args) {
    return run(kReadWait, [&](pqxx::connection& c) -> std::optional<ClusterJob> {
      pqxx::read_transaction tx(c);
      auto rows = tx.exec_params(job_select() + where, std::forward<Args>(args)...);
      if (rows.empty()) return std::nullopt;
      return cluster_job(rows[0]);
    });
  }

  // The sweep whose `column` is `value`.
  std::optional<ClusterSweep> one_sweep(const char* column, const std::string& value) {
    return run(kReadWait, [&](pqxx::connection& c) -> std::optional<ClusterSweep> {
      pqxx::read_transaction tx(c);
      auto found =
          pg::select_sweeps(tx, std::string("WHERE s.") + column + " = " + tx.quote(value));
      if (found.empty()) return std::nullopt;
      return std::move(found[0]);
    });
  }

  // f(connection) on a pooled connection; transient errors retried until `wait`.
  template <typename F>
  auto run(std::chrono::milliseconds wait, F f) -> decltype(f(std::declval<pqxx::connection&>())) {
    return pool_.with_connection(Clock::now() + wait, std::move(f));
  }

  const std::string url_, where_;
  const ClusterOptions options_;
  pg::Pool pool_;
  // The listener's (one thread calls listen()).
  std::unique_ptr<pqxx::connection> listen_conn_;
  std::vector<std::unique_ptr<Receiver>> receivers_;
  const Notified* notified_ = nullptr;
};

}  // namespace

std::unique_ptr<Cluster> open_pg_cluster(const std::string& url, ClusterOptions options) {
  return std::make_unique<PgCluster>(url, std::move(options));
}

}  // namespace otoc::server
