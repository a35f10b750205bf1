// The job service: a bounded queue in front of a worker pool that runs the
// core solver, with the store as the durable record and an in-memory index
// (status, progress, recent events) that answers polls without touching disk.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "metrics.hpp"
#include "otoc/spec.hpp"
#include "store.hpp"

namespace otoc::server {

struct JobServiceOptions {
  int workers = 1;
  int queue_size = 1000;
  long retention_count = 0;    // 0 = keep all finished jobs
  double retention_age_s = 0;  // 0 = keep forever
};

struct Submission {
  nlohmann::json status;
  std::string id;
  bool replayed = false;  // same Idempotency-Key and body as an earlier request
};

struct StreamEvent {
  std::string name;  // status, iteration, done, deleted, shutdown
  std::string id;    // SSE id: the job's event sequence number
  nlohmann::json data;
};

enum class Removal { cancelled, cancelling, deleted };

class JobService {
 public:
  JobService(Store&, Metrics&, JobServiceOptions);
  ~JobService();
  JobService(const JobService&) = delete;
  JobService& operator=(const JobService&) = delete;

  // Loads the store, re-queues what was queued or running, starts the workers.
  void start();

  // Durable before it returns. Throws HttpError: 503 queue full or shutting
  // down, 422 idempotency key reused with another body.
  Submission submit(const nlohmann::json& request, const ProblemSpec& spec,
                    const std::string& idempotency_key);

  nlohmann::json status(const std::string& id) const;  // throws 404
  // The same, serialised and cached between changes (the polling fast path).
  std::string status_text(const std::string& id, bool& finished) const;
  nlohmann::json list(const std::set<std::string>& statuses, std::size_t limit,
                      const std::string& cursor) const;
  std::string result(const std::string& id) const;  // JSON text; throws 404 / 409
  std::string spec(const std::string& id) const;    // the spec as solved; throws 404
  std::pair<Removal, nlohmann::json> cancel_or_delete(const std::string& id);

  // Server-Sent Events. The first call (first = true) yields the current
  // status; later calls wait up to `wait` for events after `seq`. Returns
  // false once the stream is over (the last event says why).
  bool next_events(const std::string& id, std::uint64_t& seq, bool first,
                   std::chrono::milliseconds wait, std::vector<StreamEvent>& out);

  // SIGTERM: refuse new jobs, end event streams, give running jobs `grace`
  // to finish, then interrupt them and leave them queued for the next start.
  void shutdown(std::chrono::milliseconds grace);

  std::size_t queue_depth() const;
  std::size_t running() const;
  int workers() const { return options_.workers; }

 private:
  struct Job;
  nlohmann::json status_json(const Job&) const;
  void push_event(Job&, std::string name, nlohmann::json data);
  void worker_loop();
  void run(const std::shared_ptr<Job>&);
  void janitor_loop();
  void prune();

  Store& store_;
  Metrics& metrics_;
  JobServiceOptions options_;

  mutable std::mutex mu_;
  std::condition_variable cv_work_;                   // queue_ gained a job, or stopping
  mutable std::condition_variable cv_events_;         // any job changed
  std::condition_variable cv_idle_;                   // a running job ended
  std::map<std::string, std::shared_ptr<Job>> jobs_;  // by id = by creation time
  struct Idem {
    std::string id, request;
  };
  std::map<std::string, Idem> idem_;  // Idempotency-Key -> job
  std::deque<std::string> queue_;     // queued job ids, FIFO
  std::size_t reserved_ = 0;          // queue slots held by submissions being committed
  std::size_t running_ = 0;
  bool accepting_ = false;
  bool stop_workers_ = false;
  bool stop_streams_ = false;
  bool stop_janitor_ = false;
  bool prune_requested_ = false;
  std::vector<std::thread> workers_;
  std::thread janitor_;
  std::condition_variable cv_janitor_;
};

}  // namespace otoc::server
