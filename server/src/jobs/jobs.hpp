// The job service: a registry of jobs and a bounded FIFO queue in front of a
// worker pool that runs the core solver, with the store as the durable
// record and an in-memory index (status, progress, recent events) that
// answers polls without touching the store.
//
// One mutex guards all of it. Its methods live in files by concern:
// jobs.cpp (admission, reads, cancel, event streams), job_workers.cpp
// (workers, retention, shutdown); the pieces without a lock are apart:
// run_solve (a solve to an outcome), job_view (the status body),
// event_ring (a job's recent events), retention (what to prune).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "budget.hpp"
#include "cluster.hpp"
#include "event_ring.hpp"
#include "idempotency.hpp"
#include "janitor.hpp"
#include "job.hpp"
#include "metrics.hpp"
#include "otoc/spec.hpp"
#include "point_source.hpp"
#include "retention.hpp"
#include "run_solve.hpp"
#include "store.hpp"

namespace otoc::server {

struct JobServiceOptions {
  int workers = 1;
  int queue_size = 1000;
  RetentionPolicy retention;
  // A running job stops at this age, fails with error type timeout and
  // keeps its best control so far; 0 = no limit.
  std::chrono::milliseconds job_timeout{0};
  // Submissions over a budget are a 422 (budget.hpp: --max-work,
  // --max-request-memory); solve_threads caps a multi-start's threads.
  Budget budget;
  // The express lane: one more worker that takes only jobs of at most this
  // estimated work, so a short job starts within seconds however many long
  // ones hold the other workers; 0 = no express lane.
  double express_work = 0;
};

// A finished job's result: a document stored whole (before compact
// results), or the result recomputed from its compact form, shared by every
// reader of the same job at the same time.
struct JobResult {
  std::string legacy;
  std::shared_ptr<const SolveResult> solution;
};

struct Submission {
  nlohmann::json status;
  std::string id;
  bool replayed = false;  // same Idempotency-Key and body as an earlier request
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
  // down, 422 idempotency key reused with another body; InvalidSpec (422)
  // naming the grid and iterations when the spec's work exceeds max_work.
  Submission submit(const nlohmann::json& request, const ProblemSpec& spec,
                    const std::string& idempotency_key);

  nlohmann::json status(const std::string& id) const;  // throws 404
  // The same, serialised and cached between changes (the polling fast path).
  std::string status_text(const std::string& id, bool& finished) const;
  // Newest first; an empty set keeps every status.
  // with_spec: each job also carries its spec as solved (?include=spec).
  nlohmann::json list(const std::set<JobStatus>& statuses, std::size_t limit,
                      const std::string& cursor, bool with_spec = false) const;
  JobResult result(const std::string& id) const;  // throws 404 / 409
  // {"J", "theta", "status"} of the result, from the summary in memory: the
  // answer to ?fields=J at any size. Null when only the result has them.
  std::optional<nlohmann::json> result_head(const std::string& id) const;
  std::string spec(const std::string& id) const;  // the spec as solved; throws 404
  std::pair<Removal, nlohmann::json> cancel_or_delete(const std::string& id);

  // Server-Sent Events. The first call (first = true) yields the current
  // status; later calls wait up to `wait` for events after `seq`. Returns
  // false once the stream is over (the last event says why).
  bool next_events(const std::string& id, std::uint64_t& seq, bool first,
                   std::chrono::milliseconds wait, std::vector<StreamEvent>& out);
  // A stream's first events (throws 404), then next_events(first = false).
  // With Last-Event-ID: the events after it, or the current status when the
  // ring no longer has them. Without: a running job's events from the ring's
  // start when it still holds the attempt's first event, else the status.
  bool open_events(const std::string& id, std::optional<std::uint64_t> last_event_id,
                   std::uint64_t& seq, std::vector<StreamEvent>& out);

  // SIGTERM: refuse new jobs, end event streams, give running jobs `grace`
  // to finish, then interrupt them and leave them queued for the next start.
  void shutdown(std::chrono::milliseconds grace);

  // Sweep points for idle workers; set before start(). wake_workers() tells
  // them the source has a point now.
  void set_point_source(PointSource* source) { points_ = source; }
  void wake_workers();

  // Nodes sharing a PostgreSQL database: the queue is the cluster's, and
  // this service holds in memory only the jobs it runs (cluster.hpp). Set
  // before start(); null = the in-memory queue of one node.
  void set_cluster(Cluster* cluster) { cluster_ = cluster; }
  Cluster* cluster() const { return cluster_; }

  std::size_t queue_depth() const;
  std::size_t running() const;
  int workers() const { return options_.workers; }

 private:
  struct Job;  // job_entry.hpp
  using JobPtr = std::shared_ptr<Job>;

  JobPtr find(const std::string& id) const;                       // under mu_; throws 404
  void require_finished(const std::string& id) const;             // under mu_; throws 404 / 409
  void require_finished(const std::string& id, JobStatus) const;  // throws 409
  JobRecord record_of(const std::string& id) const;               // not under mu_; throws 404
  [[noreturn]] void refuse_full();  // 503 queue-full, counted; not under mu_

  // Results being read, by job id: concurrent readers of one result share
  // one recomputation and one copy in memory.
  struct Expansion {
    std::mutex mu;
    std::weak_ptr<const SolveResult> value;
  };
  mutable std::mutex expansions_mu_;
  mutable std::map<std::string, std::weak_ptr<Expansion>> expansions_;

  // job_workers.cpp
  void worker_loop(bool express);
  // Blocks; null when the workers stop. `point` is set instead of returning
  // a job when no job is queued and the point source has work. The express
  // worker takes the oldest queued job within express_work, and no points.
  JobPtr take_next(bool& point, bool express);
  bool express_job_queued() const;  // under mu_
  void execute(const JobPtr&);
  void record_end(const JobPtr&, JobEnd, double seconds);
  void put_back(const JobPtr&, double seconds);
  void prune();

  // job_cluster.cpp: the same with a Cluster.
  Submission cluster_submit(JobRecord record, const ProblemSpec& spec);
  nlohmann::json cluster_view(const ClusterJob&) const;
  // This node's job if it runs it, else the database's record (throws 404).
  std::optional<ClusterJob> cluster_find(const std::string& id, JobPtr& local) const;
  nlohmann::json cluster_list(const std::set<JobStatus>&, std::size_t limit,
                              const std::string& cursor, bool with_spec) const;
  std::pair<Removal, nlohmann::json> cluster_cancel_or_delete(const std::string& id);
  bool watched_events(const std::string& id, std::uint64_t& seq, bool first,
                      std::chrono::milliseconds wait, std::vector<StreamEvent>& out);
  // A worker's last claim that found no job queued: the work channel's
  // NOTIFY count then, and when.
  struct IdleQueue {
    std::uint64_t epoch = ~std::uint64_t{0};
    std::chrono::steady_clock::time_point at{};
  };
  static constexpr std::chrono::milliseconds kClaimPoll{1500};  // a NOTIFY missed
  // The express worker claims only jobs within express_work, and takes no points.
  JobPtr cluster_take_next(bool& point, IdleQueue& idle, bool express);
  // --queue-size on the database's queue: throws 503 queue-full, else
  // holds a place until cluster_admitted() says whether it was committed.
  void cluster_admit();
  void cluster_admitted(bool committed);
  void cluster_start();
  void cluster_stop();
  void heartbeat_loop();
  void listen_loop();
  // Events of this node's runs, for the streams on other nodes that watch
  // them (watchers_): queued under mu_ as the ring numbers them, so the
  // outbox keeps the ring's order (a replay before the live events after
  // it), and sent in batches by publish_loop. Nothing when nobody watches.
  void publish(const Job&, std::uint64_t seq, EventKind, const nlohmann::json& data,
               bool replay = false);                          // under mu_
  void publish_end(const std::string& id, std::int64_t run);  // under mu_
  void publish_loop();
  void watch_heard(const std::string& payload);  // "<job> <node>" on kWatchChannel
  void relay(const std::string& payload);        // an owner's events into a watched job's ring

  Store& store_;
  Metrics& metrics_;
  PointSource* points_ = nullptr;
  Cluster* cluster_ = nullptr;
  JobServiceOptions options_;

  mutable std::mutex mu_;
  std::condition_variable cv_work_;            // queue_ gained a job, or stopping
  mutable std::condition_variable cv_events_;  // any job changed
  std::condition_variable cv_idle_;            // a running job ended
  std::map<std::string, JobPtr> jobs_;         // by id = by creation time
  IdempotencyKeys keys_{"job"};
  std::deque<std::string> queue_;  // queued job ids, FIFO
  std::size_t reserved_ = 0;       // queue slots held by submissions being committed
  std::size_t running_ = 0;
  std::size_t points_running_ = 0;           // sweep points the workers solve
  std::atomic<bool> preempt_points_{false};  // shutdown's grace is over: points stop
  bool accepting_ = false;
  bool stop_workers_ = false;
  bool stop_streams_ = false;
  bool shut_down_ = false;
  std::vector<std::thread> workers_;
  std::uint64_t work_epoch_ = 0;  // NOTIFYs heard on the work channel
  bool stop_cluster_ = false;
  std::condition_variable cv_cluster_;        // stop_cluster_ set
  std::vector<std::thread> cluster_threads_;  // heartbeat and housekeeping, LISTEN
  // Other nodes' jobs that streams here follow: a shadow entry whose ring
  // relay() feeds; dropped a while after the last stream stopped asking.
  struct Watch {
    JobPtr shadow;
    std::chrono::steady_clock::time_point used, asked;  // asked: the last keepalive sent
  };
  std::map<std::string, Watch> watched_;
  // The other nodes' watches heard on kWatchChannel: job id -> node -> the
  // watch's expiry. Kept for any job (one claimed later is relayed from its
  // start); pruned by the heartbeat loop.
  std::map<std::string, std::map<std::string, std::chrono::steady_clock::time_point>> watchers_;
  struct Outgoing {
    std::string id;
    std::int64_t run = 0;  // the lease token: a job's runs on several nodes apart
    std::uint64_t seq = 0;
    EventKind kind = EventKind::status;
    nlohmann::json data;
    bool replay = false;
    bool end = false;  // the run ended (no event)
  };
  std::mutex outbox_mu_;  // taken inside mu_, never the other way round
  std::condition_variable cv_outbox_;
  std::vector<Outgoing> outbox_;
  bool stop_publish_ = false;  // under outbox_mu_
  // cluster_admit(): the database's queue as last counted, this node's
  // submissions accepted since and being committed now.
  std::mutex admit_mu_;
  bool admit_counting_ = false;
  std::chrono::steady_clock::time_point admit_counted_at_{};
  std::size_t admit_queued_ = 0, admit_accepted_ = 0, admit_committing_ = 0;
  Janitor janitor_{std::chrono::seconds(5), [this] { prune(); }};  // retention
};

}  // namespace otoc::server
