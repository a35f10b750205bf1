// The durable record under the local engine (engine/local): records in,
// records out, each write durable before it returns, but for the writes that
// take a callback, which return at once and join the store's next group
// commit. store/sqlite implements it.
#pragma once

#include <cstdint>
#include <exception>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "engine.hpp"
#include "job.hpp"
#include "stored_result.hpp"

namespace otoc::server {

class Store {
 public:
  // Runs on the store's writer thread once a queued write is durable, with
  // its error if it could not be made so; it may queue writes, never wait.
  using Committed = std::function<void(std::exception_ptr)>;

  virtual ~Store() = default;

  // Every job without its result, oldest first.
  virtual std::vector<JobRecord> load_all() = 0;
  virtual void insert(const JobRecord&) = 0;  // a new job, queued
  // The job is running since started_ms, one attempt more.
  virtual void mark_running(const std::string& id, std::int64_t started_ms) = 0;
  // The job has ended: its status, finished_ms, summary, error and restarts,
  // and its result (empty = none) in its compact form.
  virtual void finish(const JobRecord&, const StoredResult& result) = 0;
  virtual void requeue(const std::string& id) = 0;  // queued again, not started
  virtual void annotate(const std::string& id, const JobAnnotation&) = 0;
  virtual void remove(const std::vector<std::string>& ids) = 0;
  virtual std::optional<StoredResult> result(const std::string& id) = 0;

  // Sweeps. Every sweep, oldest first, and the finished points of one.
  virtual std::vector<SweepRecord> load_sweeps() = 0;
  virtual std::vector<PointRecord> load_points(const std::string& sweep_id) = 0;
  // One finished point, and the finished points' counts (succeeded, failed):
  // a finished sweep is read from here when asked, not loaded at start.
  virtual std::optional<PointRecord> load_point(const std::string& sweep_id, std::size_t index) = 0;
  virtual std::pair<std::size_t, std::size_t> point_counts(const std::string& sweep_id) = 0;
  virtual void insert_sweep(const SweepRecord&) = 0;
  // Status and times of a sweep; queued behind the points already queued
  // when `committed` is given.
  virtual void update_sweep(const SweepRecord&, Committed committed = nullptr) = 0;
  // Points that have finished (keep = full: with their results), queued.
  virtual void insert_points(const std::string& sweep_id, std::vector<ChunkPoint>,
                             Committed committed) = 0;
  virtual void remove_sweep(const std::string& id) = 0;  // and its points
  // A chunk's claims (by its first index), counted before its points run,
  // so that a chunk running at each of several crashes is known as such.
  // claim_chunk is durable before it returns; a release gives the claim
  // back, queued (its callback may queue writes, never wait).
  virtual std::map<std::size_t, int> chunk_attempts(const std::string& sweep_id) = 0;
  virtual void claim_chunk(const std::string& sweep_id, std::size_t lo) = 0;
  virtual void release_chunk(const std::string& sweep_id, std::size_t lo) = 0;
  virtual std::optional<std::string> point_result(const std::string& sweep_id,
                                                  std::size_t index) = 0;
  // Bytes the points of a sweep take in the store (row and result texts).
  virtual std::int64_t point_bytes(const std::string& sweep_id) = 0;
  virtual bool healthy() = 0;
  // Writes what is queued (every callback runs) and takes no more; reads go on.
  virtual void close() = 0;
};

}  // namespace otoc::server
