// The queue engine: the one port through which the job and sweep services
// queue, claim and end work, in the manner of River's driver and Oban's
// engine. Two implementations: engine/local (one node: an in-memory queue
// over the SQLite store) and engine/postgres (any number of nodes sharing a
// database, which is the queue). The services hold one Engine and never ask
// which one it is.
//
// A claim hands this node a job, or a chunk of a sweep's points, under a
// lease whose token fences every write of the run: a write under a token
// the engine no longer holds writes nothing. The engine renews the leases
// of what this node holds and tells the services when one was lost (rescued
// by another node), when a cancel was asked elsewhere, and what the other
// nodes relay for the event streams here (EngineListener). Every call
// throws StoreUnavailable while the database stays unreachable, StoreError
// else.
#pragma once

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "job.hpp"
#include "retention.hpp"
#include "stored_result.hpp"

namespace otoc::server {

// A store that cannot be opened, read or written; the message says why.
class StoreError : public std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The database cannot be reached just now (a restart, a lost connection);
// retrying later may succeed. The API answers 503 with Retry-After.
class StoreUnavailable : public StoreError {
  using StoreError::StoreError;
};

struct NodeOptions {
  std::string node_id;  // unique among the nodes of a database
  std::string role = "all";
  int workers = 0;                    // solver threads on this node
  double lease_seconds = 0;           // a claim's lease (0: leases never run out, one node)
  int max_attempts = 3;               // runs a job may lose to a dead node; then it fails `lost`
  std::size_t queue_size = 1000;      // queued jobs at most (the database's, on many nodes)
  std::size_t max_queued_points = 0;  // sweep points in queued chunks at most (0: no bound)
  RetentionPolicy retention;          // finished jobs and sweeps kept
};

// A node as GET /nodes lists it.
struct NodeRow {
  std::string id, role;
  int workers = 0;
  double lease_seconds = 0;
  std::int64_t started_ms = 0, heartbeat_ms = 0, running = 0;
  bool self = false;
};

// A job as the engine has it.
struct EngineJob {
  JobRecord record;
  bool cancel_requested = false;
  std::string owner;  // the node running it, else empty
};

// A job this node now runs.
struct Claimed {
  JobRecord record;  // running, this attempt counted
  std::int64_t token = 0;
  bool cancel_requested = false;  // asked before this node heard of the job
};

// An admission: nothing inserted when the queue was full or the key taken.
template <typename Record>
struct Admitted {
  bool full = false;
  std::optional<Record> earlier;  // the first request with the same Idempotency-Key
};

enum class Removal { missing, cancelled, cancelling, deleted };

// A sweep with its points' counts, on any node.
struct EngineSweep {
  SweepRecord record;
  std::size_t succeeded = 0, failed = 0;  // points stored
  std::size_t running = 0;                // chunks claimed by a node
};

// A chunk of a sweep's points, index range [lo, hi), this node now holds.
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

// A sweep's points in chunks of at most 100, about 40 chunks a sweep: a
// small sweep spreads over many workers, a big one costs a claim and a
// write per 100 points.
inline std::size_t chunk_points(std::size_t points) {
  return std::min<std::size_t>(std::max<std::size_t>((points + 39) / 40, 1), 100);
}

// Why a job, or a chunk's point, failed as lost: the end of its error.
std::string out_of_attempts(int max_attempts);

// What the engine tells the services of this node, from its own threads.
class EngineListener {
 public:
  virtual ~EngineListener() = default;
  virtual void cancel_heard(const std::string& id) = 0;  // a job's or a sweep's
  virtual void lease_lost(std::int64_t token) = 0;       // rescued by another node
  // Another node's relay for the event streams (kWatchChannel, kEventsChannel).
  virtual void relayed(const std::string& channel, const std::string& payload) = 0;
};

// Event relay between nodes (payloads of at most kMaxPayload bytes). A node
// with a stream open on another node's job says so on kWatchChannel ("<job
// id> <node id>") at once and then every kWatchEvery; the node running the
// job relays its events on kEventsChannel until kWatchExpiry after the last
// keepalive, a new watcher first getting what the run's ring holds.
// Payload: the job's id, a newline, then {"run": lease token, "replay":
// bool, "events": [{"seq", "kind", "data"}...], "end": bool}.
inline constexpr const char* kWatchChannel = "otoc_watch";
inline constexpr const char* kEventsChannel = "otoc_events";
inline constexpr std::chrono::seconds kWatchEvery{2};
inline constexpr std::chrono::seconds kWatchExpiry = 3 * kWatchEvery;
inline constexpr std::size_t kMaxPayload = 7900;  // PostgreSQL refuses 8000 bytes

class Engine {
 public:
  virtual ~Engine() = default;
  virtual const NodeOptions& node() const = 0;
  virtual const char* store_name() const = 0;                     // "sqlite", "postgresql"
  void subscribe(EngineListener* l) { listeners_.push_back(l); }  // before start()

  // Recovers what the store holds, joins the nodes, starts renewing leases,
  // rescue and retention. stop(): the reverse; idempotent.
  virtual void start() = 0;
  virtual void stop() = 0;
  virtual bool healthy() = 0;
  virtual std::vector<NodeRow> nodes() = 0;

  // Work may be queued: counted each time any node queues or re-queues a
  // job or a chunk, so a worker that found none waits for the count to move.
  std::uint64_t work_epoch() const;
  void wait_work(std::uint64_t seen, std::chrono::milliseconds timeout);
  void wake();  // the count moves (new work, or workers stopping)

  // Jobs. Durable before it returns; the queue bound is node().queue_size.
  virtual Admitted<JobRecord> insert_job(const JobRecord&) = 0;
  virtual std::optional<EngineJob> job(const std::string& id) = 0;
  // Newest first, ids below `cursor` (empty: from the newest), at most `limit`.
  virtual std::vector<EngineJob> jobs(const std::set<JobStatus>& statuses, std::size_t limit,
                                      const std::string& cursor) = 0;
  virtual std::optional<StoredResult> result(const std::string& id) = 0;
  virtual std::size_t queued() = 0;
  // The oldest queued job, now this node's; with `max_work` > 0 (the express
  // lane) the oldest of at most that estimated work.
  virtual std::optional<Claimed> claim(double max_work) = 0;
  // The run's end, or queued again, if `token` still holds its lease; false:
  // it was lost and nothing was written.
  virtual bool finish(const JobRecord&, const StoredResult&, std::int64_t token) = 0;
  virtual bool requeue(const std::string& id, std::int64_t token) = 0;
  // Queued: cancelled. Running: cancel requested (its node hears of it).
  // Finished: deleted. `out`: the job after the change.
  virtual Removal cancel_or_delete(const std::string& id, EngineJob& out) = 0;
  // Its name, notes and tags, durable; `out`: the job after the change.
  // False: no such job.
  virtual bool annotate(const std::string& id, const JobAnnotation&, EngineJob& out) = 0;

  // Sweeps: stored with their chunks in one transaction. The bound is
  // node().max_queued_points; a sweep admitted at the same moment on
  // another thread or node may pass it by its own points, never more.
  virtual Admitted<SweepRecord> insert_sweep(const SweepRecord&) = 0;
  virtual std::optional<EngineSweep> sweep(const std::string& id) = 0;
  virtual std::vector<EngineSweep> sweeps(const std::set<JobStatus>& statuses, std::size_t limit,
                                          const std::string& cursor) = 0;
  virtual std::map<JobStatus, std::size_t> sweep_counts() = 0;
  // The points of every sweep's queued chunks: what waits to run.
  virtual std::size_t queued_points() = 0;
  virtual std::optional<PointRecord> sweep_point(const std::string& id, std::size_t index) = 0;
  virtual std::vector<PointRecord> sweep_points(const std::string& id) = 0;  // index order
  virtual std::optional<std::string> point_result(const std::string& id, std::size_t index) = 0;
  virtual std::int64_t point_bytes(const std::string& id) = 0;  // the points' stored text
  // The oldest sweep's first queued chunk, now this node's.
  virtual std::optional<SweepChunk> claim_chunk() = 0;
  // The chunk's new points, written only while its lease is this claim's; an
  // `over` write that settles the sweep's last chunk ends the sweep with it.
  // `done` runs once the write is durable (on the engine's thread, maybe
  // before this returns): it may not call the engine.
  using ChunkWritten = std::function<void(const ChunkWrite&)>;
  virtual void write_chunk(const SweepChunk&, std::vector<ChunkPoint>, ChunkEnd,
                           ChunkWritten done) = 0;
  // This node lets the lease of `token` run out: it cannot do the work.
  virtual void forget(std::int64_t token) = 0;
  // Unfinished: cancelled (queued chunks with it; running ones hear of it).
  // Finished: deleted. `out`: the sweep after the change.
  virtual Removal cancel_or_delete_sweep(const std::string& id, EngineSweep& out) = 0;

  // To the other nodes' listeners (best effort; nothing on one node).
  virtual void relay(const std::string& channel, const std::vector<std::string>& payloads) = 0;

 protected:
  std::vector<EngineListener*> listeners_;

 private:
  mutable std::mutex work_mu_;
  std::condition_variable work_cv_;
  std::uint64_t work_epoch_ = 0;
};

}  // namespace otoc::server
