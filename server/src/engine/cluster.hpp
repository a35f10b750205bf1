// The job service's view of the other nodes sharing its PostgreSQL database
// (issue 11): the queue is the database's, not this process's. Workers claim
// jobs (FOR UPDATE SKIP LOCKED) under a lease this node renews by heartbeat;
// every write of a run's end is fenced by the lease's token; any node reads,
// cancels and deletes any job; housekeeping (rescue of expired leases,
// retention) runs on one node at a time. The job service holds in memory
// only the jobs this node runs. Without --database-url there is no Cluster
// and the service keeps its in-memory queue (SQLite, one node).
//
// No libpqxx here: pg_cluster.cpp implements it. Every call throws
// StoreUnavailable when the database stays unreachable, StoreError else.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "job.hpp"
#include "retention.hpp"
#include "store.hpp"
#include "stored_result.hpp"

namespace otoc::server {

struct ClusterOptions {
  std::string node_id;  // unique among the nodes of the database
  std::string role;     // all, api or worker (for GET /nodes)
  int workers = 0;      // solver threads on this node (for GET /nodes)
  double lease_seconds = 30;
  int max_attempts = 3;
};

// A job as the database has it.
struct ClusterJob {
  JobRecord record;
  bool cancel_requested = false;
  std::string owner;  // the node running it, else empty
};

// A job this node's worker now runs: the lease's token fences its writes.
struct Claimed {
  JobRecord record;
  std::int64_t token = 0;
  bool cancel_requested = false;  // asked before this node heard of the job
};

// A lease this node still holds after a heartbeat.
struct Held {
  std::string id;
  std::int64_t token = 0;
  bool cancel_requested = false;
};

enum class ClusterRemoval { missing, cancelled, cancelling, deleted };

struct Housekeeping {
  bool ran = false;  // false: another node holds the housekeeping lock
  std::vector<std::string> requeued, failed, pruned;
  std::size_t chunks_requeued = 0;  // sweep chunks whose lease expired
  std::vector<std::string> pruned_sweeps;
};

// Sweeps across nodes: a sweep's points in chunks, index ranges [lo, hi)
// created with the sweep, claimed and leased as jobs are (pg_sweeps.hpp).
struct ClusterSweep {
  SweepRecord record;
  std::size_t succeeded = 0, failed = 0;  // points stored, on any node
  std::size_t running = 0;                // chunks claimed by a node
};

// A chunk this node now holds; `token` fences its writes.
struct SweepChunk {
  std::string sweep_id;
  std::size_t lo = 0, hi = 0;
  std::int64_t token = 0;
  std::vector<std::size_t> todo;  // its indices without a stored point, ascending
  bool cancel_requested = false;
  int attempts = 0;  // its claims, this one included (a release gives its one back)
  // Set when its lease ran out on every attempt --max-attempts allows: the
  // error its points without a row are stored with, unsolved, as a job that
  // keeps killing its nodes fails as lost.
  std::string lost_error;
};

struct ChunkPoint {
  PointRecord point;
  std::string result;  // keep = full: the whole result, else empty
};

// What a write of a chunk's points says about the chunk: more follow
// (none); its last write (over: every point done, or stopped by a cancel);
// this node lets it go (release: the rest queued again for any node).
enum class ChunkEnd { none, over, release };

struct ChunkWrite {
  bool held = false;  // false: the lease was lost (or the sweep deleted); nothing was written
  bool cancel_requested = false;
  std::optional<JobStatus> ended;  // the sweep ended with this write
};

class Cluster {
 public:
  virtual ~Cluster() = default;
  virtual const ClusterOptions& options() const = 0;

  // This node's row in `nodes`: written at start, renewed by heartbeat(),
  // removed at a clean stop.
  virtual void join() = 0;
  virtual void leave() = 0;
  // Renews the node's row, the leases of the runs it has (by token) and of
  // the sweep chunks it has (by token; no more: a claim nobody runs expires);
  // the leases it still holds (a run or chunk it does not hold was rescued:
  // its solves must stop).
  struct Beat {
    std::vector<Held> runs;
    std::vector<std::int64_t> chunks;
  };
  virtual Beat heartbeat(const std::vector<std::int64_t>& tokens,
                         const std::vector<std::int64_t>& chunk_tokens) = 0;
  // Rescue of expired leases, then retention, under the housekeeping lock.
  virtual Housekeeping housekeeping(const RetentionPolicy&) = 0;

  // The oldest queued job, now this node's; none when nothing is queued.
  // With `max_work` > 0 (the express lane) the oldest of at most that work.
  virtual std::optional<Claimed> claim(double max_work) = 0;
  // The run's end (or, interrupted by shutdown, queued again) if the lease
  // is still this run's; false: it was lost and nothing was written.
  virtual bool finish(const JobRecord&, const StoredResult&, std::int64_t token) = 0;
  virtual bool requeue(const std::string& id, std::int64_t token) = 0;

  virtual std::optional<ClusterJob> job(const std::string& id) = 0;
  virtual std::optional<ClusterJob> job_by_key(const std::string& idempotency_key) = 0;
  // Newest first, ids below `cursor` (empty: from the newest), at most `limit`.
  virtual std::vector<ClusterJob> jobs(const std::set<JobStatus>& statuses, std::size_t limit,
                                       const std::string& cursor) = 0;
  // A queued job is cancelled, a running one marked cancel-requested (its
  // owner hears of it through kCancelChannel), a finished one deleted.
  // `out` is the job after the change (unless deleted or missing).
  virtual ClusterRemoval cancel_or_delete(const std::string& id, ClusterJob& out) = 0;
  // Jobs queued in the database, counted up to `at_most` (0: all of them).
  virtual std::size_t queued(std::size_t at_most = 0) = 0;
  // The live nodes: a heartbeat within their lease.
  virtual nlohmann::json nodes() = 0;

  // Sweeps. The sweep and its chunks of `chunk_points` in one transaction
  // that wakes every node's workers; a duplicate idempotency key throws.
  virtual void insert_sweep(const SweepRecord&, std::size_t chunk_points) = 0;
  virtual std::optional<ClusterSweep> sweep(const std::string& id) = 0;
  virtual std::optional<ClusterSweep> sweep_by_key(const std::string& idempotency_key) = 0;
  // Newest first, ids below `cursor` (empty: from the newest), at most `limit`.
  virtual std::vector<ClusterSweep> sweeps(const std::set<JobStatus>& statuses, std::size_t limit,
                                           const std::string& cursor) = 0;
  virtual std::map<JobStatus, std::size_t> sweep_counts() = 0;
  virtual std::optional<PointRecord> sweep_point(const std::string& id, std::size_t index) = 0;
  // The oldest sweep's first queued chunk, now this node's; none when none is queued.
  virtual std::optional<SweepChunk> claim_chunk() = 0;
  // The chunk's new points, written only while its lease is this claim's;
  // an `over` write that settles the sweep's last chunk ends the sweep in the
  // same transaction.
  virtual ChunkWrite write_chunk(const SweepChunk&, const std::vector<ChunkPoint>&, ChunkEnd) = 0;
  // An unfinished sweep is cancelled (its queued chunks with it; the nodes
  // running the others hear of it through kCancelChannel), a finished one
  // deleted. `out` is the sweep after the change (unless deleted or missing).
  virtual ClusterRemoval cancel_or_delete_sweep(const std::string& id, ClusterSweep& out) = 0;

  // NOTIFYs each payload (at most kMaxPayload bytes) on `channel`, in one
  // transaction; a best effort (a failure is logged by the caller, not retried).
  virtual void notify(const std::string& channel, const std::vector<std::string>& payloads) = 0;

  // Waits up to `wait` for notifications on the work, cancel, watch and events channels
  // (its own connection; reconnects), calling `on` for each.
  using Notified = std::function<void(const std::string& channel, const std::string& payload)>;
  virtual void listen(std::chrono::milliseconds wait, const Notified& on) = 0;
};

// A NOTIFY on it tells idle workers a job or a sweep's chunk may be queued.
inline constexpr const char* kWorkChannel = "otoc_work";
inline constexpr const char* kCancelChannel = "otoc_cancel";  // payload: the job's or sweep's id
// Events are relayed on demand. A node with a stream open on another node's
// job NOTIFYs kWatchChannel ("<job id> <node id>") at once and then every
// kWatchEvery while the stream stays open; every node notes the watch (so
// a job claimed later is relayed from its first event), and the node
// running the job relays it until kWatchExpiry after the last keepalive.
// A new watcher first gets a replay of what the owner's event ring holds.
inline constexpr const char* kWatchChannel = "otoc_watch";
inline constexpr std::chrono::seconds kWatchEvery{2};
inline constexpr std::chrono::seconds kWatchExpiry = 3 * kWatchEvery;
// Payload: the job's id, a newline (a node that does not watch the job
// rejects it there, unparsed), then {"run": lease token, "replay": bool,
// "events": [{"seq", "kind", "data"}...], "end": bool}, from the node running
// the job. seq is the owner's ring number: a watcher drops what it has.
inline constexpr const char* kEventsChannel = "otoc_events";
// PostgreSQL refuses a NOTIFY payload of 8000 bytes or more.
inline constexpr std::size_t kMaxPayload = 7900;

}  // namespace otoc::server
