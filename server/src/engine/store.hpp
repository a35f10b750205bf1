// The durable job store, as the job service sees it: records in, records
// out, each write committed before it returns. The service never asks which
// database is behind it (store/sqlite, engine/postgres implement it).
#pragma once

#include <cstdint>
#include <exception>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "job.hpp"
#include "stored_result.hpp"

namespace otoc::server {

// The durable part of a sweep: its document once, canonical (axes as values),
// and nothing per point until the point has finished.
struct SweepRecord {
  std::string id;
  JobStatus status = JobStatus::queued;  // a sweep's status has the job's five names
  std::string request;                   // the submitted body, canonical (idempotency check)
  std::string document;                  // codec::to_json(Sweep): what is expanded
  std::string idempotency_key;           // empty = none
  std::int64_t created_ms = 0, started_ms = 0, finished_ms = 0;  // 0 = not yet
  std::size_t points = 0;
};

// A finished point: succeeded or failed, and its table row (codec::point_row).
struct PointRecord {
  std::size_t index = 0;
  JobStatus status = JobStatus::succeeded;
  std::string row;
};

// A store that cannot be opened, read or written; the message says why.
class StoreError : public std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The database cannot be reached just now (a restart, a lost connection);
// retrying later may succeed. The API answers 503 with Retry-After.
class StoreUnavailable : public StoreError {
  using StoreError::StoreError;
};

class Store {
 public:
  // Called on the store's writer thread once a queued write is durable, with
  // its error if it could not be made so.
  using Committed = std::function<void(std::exception_ptr)>;

  virtual ~Store() = default;

  // Every job without its result, oldest first.
  virtual std::vector<JobRecord> load_all() = 0;

  // Each returns once the change is durable; each throws StoreError.
  virtual void insert(const JobRecord&) = 0;  // a new job, queued
  // The job is running since started_ms, one attempt more.
  virtual void mark_running(const std::string& id, std::int64_t started_ms) = 0;
  // The job has ended: its status, finished_ms, summary, error and restarts,
  // and its result (empty = none) in its compact form.
  virtual void finish(const JobRecord&, const StoredResult& result) = 0;
  virtual void requeue(const std::string& id) = 0;  // queued again, not started
  virtual void remove(const std::vector<std::string>& ids) = 0;

  virtual std::optional<StoredResult> result(const std::string& id) = 0;

  // Sweeps. Every sweep, oldest first, and the finished points of one.
  virtual std::vector<SweepRecord> load_sweeps() = 0;
  virtual std::vector<PointRecord> load_points(const std::string& sweep_id) = 0;
  virtual void insert_sweep(const SweepRecord&) = 0;
  // Status and times of a sweep (its id, status, started_ms, finished_ms).
  virtual void update_sweep(const SweepRecord&) = 0;
  // The same, queued behind the points already queued (see finish_point):
  // returns at once, `committed` runs once it is durable.
  virtual void update_sweep(SweepRecord, Committed committed) = 0;
  // A point has finished; result_json (keep = full) may be empty. Unlike
  // the other writes this one returns at once: the point joins the store's
  // next group commit, off the caller's thread, and `committed` runs on the
  // store's writer thread once it is durable (with the error if it could
  // not be stored). `committed` may queue writes but must not wait for one.
  virtual void finish_point(const std::string& sweep_id, PointRecord, std::string result_json,
                            Committed committed) = 0;
  virtual void remove_sweep(const std::string& id) = 0;  // and its points
  virtual std::optional<std::string> point_result(const std::string& sweep_id,
                                                  std::size_t index) = 0;
  // Bytes the points of a sweep take in the store (row and result texts).
  virtual std::int64_t point_bytes(const std::string& sweep_id) = 0;
  virtual bool healthy() = 0;
};

}  // namespace otoc::server
