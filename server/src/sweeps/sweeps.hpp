// Parameter sweeps as a service: a sweep document accepted once (validated
// by the codec, stored as one record with its points in chunks, index
// ranges of them), its points solved by this node's workers as tasks of
// this work source, each finished point stored as one compact row (its
// codec::point_row) before it shows. An unfinished point has no row, so a
// restart, or the node that takes a chunk over, solves exactly the points
// without one.
//
// The engine holds every sweep and answers every read, so a sweep looks the
// same from any node; this node holds only the chunks its workers solve.
// sweeps.cpp: admission, reads, cancel; sweep_points.cpp: the chunks.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "budget.hpp"
#include "engine.hpp"
#include "metrics.hpp"
#include "otoc/codec/sweep.hpp"
#include "work_source.hpp"

namespace otoc::server {

// A job's bounds, applied to each point: a sweep with a point over a job's
// budget, or keep = full over --max-keep-bytes, is refused (422 at the axis
// value; budget.hpp), and a point still running at the workers' deadline
// stops, failed with a "timeout: ..." error and its best control's summary,
// while the sweep goes on. The points waiting to run are the engine's to
// bound (NodeOptions::max_queued_points), as queued jobs are.
struct SweepLimits {
  Budget budget;
};

struct SweepSubmission {
  nlohmann::json status;
  std::string id;
  bool replayed = false;
};

class SweepService final : public WorkSource, EngineListener {
 public:
  SweepService(Engine&, Metrics&, SweepLimits limits = {});

  // Durable before it returns; throws HttpError 422 for a reused key.
  SweepSubmission submit(const nlohmann::json& request, codec::Sweep sweep,
                         const std::string& idempotency_key);
  // Throws 404. `detail`: each axis's values and the canonical document
  // (codec::to_json) too, which a map of the sweep needs. The views carry
  // no links: the HTTP layer adds them.
  nlohmann::json status(const std::string& id, bool detail = true) const;
  // Newest first, from just below `cursor` (an id; empty = the newest), at
  // most `limit`; {"sweeps": [...], "next_cursor": id or null}.
  nlohmann::json list(const std::set<JobStatus>&, std::size_t limit,
                      const std::string& cursor = {}) const;
  // The table of finished points, in index order, with the chosen columns
  // (all when empty; throws 400 naming an unknown one), as JSON
  // ({"columns": {name: [a value per point]}}) or CSV, in pieces: a call
  // appends the next piece to its argument, false once there is none. The
  // rows are copied once; the JSON is built a column at a time as text,
  // never as a document. `admit` is called first with the bytes it may
  // take (and throws to refuse).
  using Pieces = std::function<bool(std::string&)>;
  Pieces table(const std::string& id, const std::vector<std::string>& columns, bool csv,
               const std::function<void(double bytes)>& admit = {}) const;
  nlohmann::json point(const std::string& id, std::size_t index) const;  // 404
  // The point's full result: the stored one (keep = full), or the point
  // solved again (a solve is deterministic), on this thread with the
  // threads its run had: `admit` is called first with its estimated peak
  // bytes (and throws to refuse it), then the solve stops when `stop` says
  // so (a timeout or a client gone: 503). 409 while not finished.
  std::string point_result(const std::string& id, std::size_t index,
                           const std::function<void(double bytes)>& admit = {},
                           const std::function<StopRequest()>& stop = {}) const;
  // Unfinished: cancelled (its running points stop); finished: deleted.
  std::pair<Removal, nlohmann::json> cancel_or_delete(const std::string& id);
  bool finished(const std::string& id) const;  // throws 404
  // Waits until a sweep's end is written here, or for `timeout`: an event
  // stream paces its progress but sends `done` the moment it happens here.
  void wait_finished(std::chrono::milliseconds timeout) const;
  std::int64_t stored_point_bytes(const std::string& id) const;
  std::map<JobStatus, std::size_t> counts_by_status() const;  // for GET /metrics

  // WorkSource: a point of a chunk this node holds, or of the next claimed.
  Task take(bool express) override;
  void stopping() override;
  void drained() override;  // the chunks still held go back to the queue

 private:
  struct Chunk;  // a chunk this node holds (sweep_points.cpp)
  using ChunkPtr = std::shared_ptr<Chunk>;
  EngineSweep find(const std::string& id) const;                           // 404
  std::shared_ptr<const codec::Sweep> document(const SweepRecord&) const;  // parsed once
  nlohmann::json view(const EngineSweep&, bool detail) const;
  // The chosen columns (all when none are asked for; 400 for an unknown
  // one) and the finished rows' text.
  struct TableCopy {
    std::vector<std::string> columns, rows;
  };
  TableCopy copy_table(const std::string& id, const std::vector<std::string>& wanted) const;

  // sweep_points.cpp
  ChunkPtr claim_chunk();
  void solve_point(const ChunkPtr&, std::size_t index, const Stop&);
  // The chunk's solved points to the engine: its end once nothing is left
  // to take and nothing runs, else at most every kWriteEvery.
  void write(const ChunkPtr&, ChunkEnd when_over = ChunkEnd::over);
  void cancel_heard(const std::string& id) override;
  void lease_lost(std::int64_t token) override;
  void relayed(const std::string&, const std::string&) override {}

  Engine& engine_;
  Metrics& metrics_;
  const SweepLimits limits_;
  mutable std::mutex mu_;
  mutable std::condition_variable cv_finished_;  // a sweep's end was written here
  bool accepting_ = true;
  // The chunks this node holds, the parsed documents of the sweeps it has
  // seen, and the engine's work count when a claim last found none.
  std::vector<ChunkPtr> chunks_;
  mutable std::map<std::string, std::shared_ptr<const codec::Sweep>> documents_;
  std::uint64_t idle_epoch_ = ~std::uint64_t{0};
  std::chrono::steady_clock::time_point idle_at_{};
};

}  // namespace otoc::server
