// The durable job store: one SQLite file in WAL mode. Writes go through one
// writer thread that commits whatever is pending in a single transaction
// (group commit), so each write is fsync'ed (synchronous=FULL) before its
// caller returns, and a burst of submissions shares the fsyncs.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <future>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

struct sqlite3;

namespace otoc::server {

struct JobRow {
  std::string id;
  std::string status;           // queued, running, succeeded, failed, cancelled
  std::string problem;          // incentive, propaganda, awareness
  std::string request;          // the submitted body, canonical JSON (idempotency check)
  std::string spec;             // the parsed spec with defaults filled in (what is solved)
  std::string idempotency_key;  // empty = none
  std::int64_t created_ms = 0, started_ms = 0, finished_ms = 0;  // 0 = not yet
  std::string summary;                                           // JSON, finished jobs
  std::string error;                                             // JSON, failed jobs
  int attempts = 0;  // times a worker started it (a restart makes it > 1)
};

class Store {
 public:
  explicit Store(const std::filesystem::path& data_dir);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  // Every job without its result, oldest first.
  std::vector<JobRow> load_all();

  // Each returns once the change is committed to disk.
  void insert(const JobRow&);
  void mark_running(const std::string& id, std::int64_t started_ms);
  void finish(const JobRow& row, const std::string& result_json);
  void requeue(const std::string& id);
  void remove(const std::vector<std::string>& ids);

  std::optional<std::string> result(const std::string& id);
  bool healthy();

 private:
  using Op = std::function<void(sqlite3*)>;
  void write(Op op);
  void writer_loop();

  int lock_fd_ = -1;        // flock on data_dir/otoc.lock: one server per store
  sqlite3* wdb_ = nullptr;  // writer thread only
  sqlite3* rdb_ = nullptr;  // readers, under read_mu_
  std::mutex read_mu_;

  struct Pending {
    Op op;
    std::promise<void> done;
  };
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Pending> pending_;
  bool stop_ = false;
  std::thread writer_;
};

}  // namespace otoc::server
