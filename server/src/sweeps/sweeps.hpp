// Parameter sweeps as a service: a sweep document accepted once (validated
// by the codec, stored as one row), its points solved by the job service's
// workers through the PointSource interface, each finished point stored as
// one compact row (its codec::point_row) before it shows. An unfinished
// point has no row, so a restart runs exactly the points without one.
//
// One node (SQLite) holds every sweep in memory. Many nodes on one
// PostgreSQL database (the job service's Cluster) share each sweep's points
// in chunks claimed from the database, and answer every read from it
// (sweep_cluster.cpp); a node then holds only the chunks its workers solve.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "cluster.hpp"
#include "idempotency.hpp"
#include "janitor.hpp"
#include "jobs.hpp"
#include "metrics.hpp"
#include "otoc/codec/sweep.hpp"
#include "point_source.hpp"
#include "retention.hpp"
#include "store.hpp"

namespace otoc::server {

// A job's bounds, applied to each point: a sweep with a point over a job's
// budget, or keep = full over --max-keep-bytes, is refused (422 at the axis
// value; budget.hpp), and a point still running at point_timeout stops,
// failed with a "timeout: ..." error and its best control's summary, while
// the sweep goes on. A sweep that would take the points waiting to run past
// max_queued_points is a 503 with Retry-After. 0 = no bound.
struct SweepLimits {
  std::chrono::milliseconds point_timeout{0};
  Budget budget;
  std::size_t max_queued_points = 0;
};

struct SweepSubmission {
  nlohmann::json status;
  std::string id;
  bool replayed = false;
};

enum class SweepRemoval { cancelled, deleted };

class SweepService final : public PointSource {
 public:
  // Finished sweeps are pruned (with their points) by `retention`, as jobs are.
  SweepService(Store&, Metrics&, JobService&, RetentionPolicy retention = {},
               SweepLimits limits = {});
  // Waits for the points still being committed (the workers have stopped).
  ~SweepService() override;

  // Loads the store's sweeps; unfinished ones continue. Before jobs.start().
  void start();

  // Durable before it returns; throws HttpError 422 for a reused key.
  SweepSubmission submit(const nlohmann::json& request, codec::Sweep sweep,
                         const std::string& idempotency_key);
  // Throws 404. `detail`: each axis's values and the canonical document
  // (codec::to_json) too, which a map of the sweep needs.
  nlohmann::json status(const std::string& id, bool detail = true) const;
  // Newest first, from just below `cursor` (an id; empty = the newest), at
  // most `limit`; {"sweeps": [...], "next_cursor": id or null}.
  nlohmann::json list(const std::set<JobStatus>&, std::size_t limit,
                      const std::string& cursor = {}) const;
  // The table of finished points, in index order, with the chosen columns
  // (all when empty; throws 400 naming an unknown one).
  nlohmann::ordered_json table_json(const std::string& id,
                                    const std::vector<std::string>& columns) const;
  std::string table_csv(const std::string& id, const std::vector<std::string>& columns) const;
  nlohmann::json point(const std::string& id, std::size_t index) const;  // 404
  // The point's full result: the stored one (keep = full), or the point
  // solved again (a solve is deterministic). 409 while not finished.
  std::string point_result(const std::string& id, std::size_t index) const;
  std::pair<SweepRemoval, nlohmann::json> cancel_or_delete(const std::string& id);
  bool finished(const std::string& id) const;  // throws 404
  // Waits until the sweep has finished or is deleted, or for `timeout`: an
  // event stream paces its progress but sends `done` the moment it happens.
  void wait_finished(const std::string& id, std::chrono::milliseconds timeout) const;
  std::int64_t stored_point_bytes(const std::string& id) const;

  // PointSource
  bool has_point() override;
  bool run_point(const std::atomic<bool>& preempt) override;
  void notified(const std::string& channel, const std::string& payload) override;
  std::vector<std::int64_t> lease_tokens() override;  // the chunks this node holds
  void leases_renewed(const std::vector<std::int64_t>& sent,
                      const std::vector<std::int64_t>& held) override;

  // For GET /metrics.
  std::map<JobStatus, std::size_t> counts_by_status() const;

 private:
  struct Entry;
  using EntryPtr = std::shared_ptr<Entry>;
  EntryPtr find(const std::string& id) const;  // under mu_; 404
  // The chosen columns (all when none are asked for; 400 for an unknown one)
  // and the finished rows' text, copied under mu_ so they parse outside it.
  struct TableCopy {
    std::vector<std::string> columns, rows;
  };
  TableCopy copy_table(const std::string& id, const std::vector<std::string>& wanted) const;
  void persist(const SweepRecord&);
  void prune();          // retention: drops finished sweeps beyond the policy
  void request_prune();  // under mu_
  // On the store's writer thread: the point is durable (or could not be
  // stored: err), so it shows.
  void point_committed(const EntryPtr&, std::size_t index, bool ok, std::string row,
                       std::exception_ptr err);
  // Under mu_: a sweep none of whose points waits or runs has ended; its
  // record to store, once, with a commit counted. store_end() (outside mu_)
  // queues it behind its points.
  std::optional<SweepRecord> settle(const EntryPtr&);
  void store_end(SweepRecord);

  // The status body, from either mode's counts.
  struct Counts {
    std::size_t queued = 0, running = 0, succeeded = 0, failed = 0, cancelled = 0;
  };
  static nlohmann::json view_of(const SweepRecord&, const codec::Sweep&, const Counts&,
                                std::optional<double> rate, bool detail);

  // sweep_cluster.cpp: the same on many nodes.
  struct Chunk;  // a chunk this node holds
  using ChunkPtr = std::shared_ptr<Chunk>;
  ClusterSweep cluster_find(const std::string& id) const;                  // 404
  std::shared_ptr<const codec::Sweep> document(const SweepRecord&) const;  // parsed once
  nlohmann::json cluster_view(const ClusterSweep&, bool detail) const;
  SweepSubmission cluster_submit(const std::string& canonical, codec::Sweep,
                                 const std::string& key);
  nlohmann::json cluster_list(const std::set<JobStatus>&, std::size_t limit,
                              const std::string& cursor) const;
  nlohmann::json cluster_point(const std::string& id, std::size_t index) const;
  std::string cluster_point_result(const std::string& id, std::size_t index) const;
  std::pair<SweepRemoval, nlohmann::json> cluster_cancel_or_delete(const std::string& id);
  bool cluster_has_point() const;  // under mu_
  bool cluster_run_point(const std::atomic<bool>& preempt);
  ChunkPtr claim_chunk();
  // The chunk's solved points to the database: its end once nothing is left
  // to take and nothing runs, else at most every kWriteEvery.
  void write(const ChunkPtr&, ChunkEnd when_over = ChunkEnd::over);

  Store& store_;
  Metrics& metrics_;
  JobService& jobs_;
  Cluster* cluster_ = nullptr;  // many nodes: set by start() from the job service
  mutable std::mutex mu_;
  std::map<std::string, EntryPtr> sweeps_;  // by id = by creation time
  IdempotencyKeys keys_{"sweep"};
  std::size_t waiting_ = 0;          // points not yet taken, over all sweeps
  std::size_t reserved_points_ = 0;  // of sweeps admitted, not yet stored
  std::size_t committing_ = 0;       // writes queued in the store, not yet committed
  std::condition_variable cv_committed_;
  mutable std::condition_variable cv_finished_;  // a sweep finished or was deleted
  SweepLimits limits_;
  RetentionPolicy retention_;
  Janitor janitor_{std::chrono::seconds(5), [this] { prune(); }};  // retention
  // Many nodes, under mu_: the chunks this node holds, the parsed documents
  // of the sweeps it has seen, and whether a chunk may be queued (set by a
  // NOTIFY on the work channel, cleared by a claim that found none, and
  // assumed again a while after that, for a NOTIFY missed).
  std::vector<ChunkPtr> chunks_;
  mutable std::map<std::string, std::shared_ptr<const codec::Sweep>> documents_;
  bool chunks_queued_ = true;
  std::uint64_t work_notices_ = 0;
  std::chrono::steady_clock::time_point found_none_{};
};

}  // namespace otoc::server
