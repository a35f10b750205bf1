// The durable job store, as the job service sees it: records in, records
// out, each write committed before it returns. The service never asks which
// database is behind it; open_sqlite_store is the one implementation today.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "job.hpp"

namespace otoc::server {

// A store that cannot be opened, read or written; the message says why.
class StoreError : public std::runtime_error {
  using std::runtime_error::runtime_error;
};

class Store {
 public:
  virtual ~Store() = default;

  // Every job without its result, oldest first.
  virtual std::vector<JobRecord> load_all() = 0;

  // Each returns once the change is durable; each throws StoreError.
  virtual void insert(const JobRecord&) = 0;  // a new job, queued
  // The job is running since started_ms, one attempt more.
  virtual void mark_running(const std::string& id, std::int64_t started_ms) = 0;
  // The job has ended: its status, finished_ms, summary, error and restarts,
  // and its result document (empty = none).
  virtual void finish(const JobRecord&, const std::string& result_json) = 0;
  virtual void requeue(const std::string& id) = 0;  // queued again, not started
  virtual void remove(const std::vector<std::string>& ids) = 0;

  virtual std::optional<std::string> result(const std::string& id) = 0;
  virtual bool healthy() = 0;
};

// data_dir/otoc.db, created if missing and migrated to the current schema;
// data_dir/otoc.lock keeps a second server out. Throws StoreError, also for
// a database written by a newer otoc-server.
std::unique_ptr<Store> open_sqlite_store(const std::filesystem::path& data_dir);

}  // namespace otoc::server
