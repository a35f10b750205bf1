// The job service: admission, reads, cancel and event streams of jobs, over
// the engine (engine.hpp), which queues and records them, and the work
// source (work_source.hpp) whose tasks are this node's runs of them. The
// service holds in memory only the jobs this node runs (their live
// progress and event rings) and those event streams here follow (their
// rings, fed by this node's runs or relayed from the node running them);
// everything else it asks the engine.
//
// Its methods live in files by concern: jobs.cpp (admission, reads,
// cancel), job_runs.cpp (a claimed job through run_solve to its end),
// job_events.cpp (streams, and the relay of events between nodes).
#pragma once

#include <atomic>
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
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "budget.hpp"
#include "engine.hpp"
#include "event_ring.hpp"
#include "job.hpp"
#include "job_query.hpp"
#include "job_view.hpp"
#include "metrics.hpp"
#include "otoc/spec.hpp"
#include "run_solve.hpp"
#include "work_source.hpp"

namespace otoc::server {

struct JobServiceOptions {
  // Submissions over a budget are a 422 (budget.hpp: --max-work,
  // --max-request-memory); solve_threads caps a multi-start's threads.
  Budget budget;
  // The express lane takes only jobs of at most this estimated work, so a
  // short job starts within seconds however many long ones hold the other
  // workers; 0 = no express lane.
  double express_work = 0;
};

// A finished job's result: a document stored whole (before compact
// results), or the result recomputed from its compact form, shared by every
// reader of the same job at the same time.
struct JobResult {
  std::string legacy;
  std::shared_ptr<const SolveResult> solution;
  bool gradient_norm_known = true;  // false: stored by 0.1.0 without it (Expanded)
};

struct Submission {
  nlohmann::json status;
  std::string id;
  bool replayed = false;  // same Idempotency-Key and body as an earlier request
};

class JobService final : public WorkSource, EngineListener {
 public:
  JobService(Engine&, Metrics&, JobServiceOptions);
  ~JobService() override;
  JobService(const JobService&) = delete;
  JobService& operator=(const JobService&) = delete;

  // Durable before it returns. Throws HttpError: 503 queue full or shutting
  // down, 422 idempotency key reused with another body; InvalidSpec (422)
  // naming the grid and iterations when the spec's work exceeds max_work.
  Submission submit(const nlohmann::json& request, const ProblemSpec& spec,
                    const std::string& idempotency_key);

  nlohmann::json status(const std::string& id) const;  // throws 404
  // The same, serialised; cached between changes for a job running here
  // (the polling fast path).
  std::string status_text(const std::string& id, bool& finished) const;
  // The jobs the query matches, in its order (newest first unless it
  // sorts), at most `limit` after `cursor` (the next_cursor of the page
  // before), as status bodies: a job's spec (?include=spec) is the
  // caller's to add, one at a time (spec()). A cursor that names no
  // position of this order is a 400.
  nlohmann::json list(const JobQuery&, std::size_t limit, const std::string& cursor) const;
  // PATCH /jobs/{id}: its name, notes and tags, as a JSON merge patch
  // (null clears a member); returns the status body. Throws 404, 422 naming
  // the member.
  nlohmann::json annotate(const std::string& id, const nlohmann::json& patch);
  JobResult result(const std::string& id) const;  // throws 404 / 409
  // {"J", "theta", "status"} of the result, from the summary: the answer to
  // ?fields=J at any size. Null when only the result has them.
  std::optional<nlohmann::json> result_head(const std::string& id) const;
  std::string spec(const std::string& id) const;  // the spec as solved; throws 404
  std::pair<Removal, nlohmann::json> cancel_or_delete(const std::string& id);  // 404

  // Server-Sent Events. A stream's first events (throws 404), then
  // next_events. With Last-Event-ID: the events after it, also after the
  // job ended, or the current status when the ring no longer has them.
  // Without: a running job's events from the ring's start when it still
  // holds the attempt's first event, else the status. A finished job's
  // stream ends with done, whose id is one past the last event's.
  // next_events waits up to `wait` for events after `seq`; false once the
  // stream is over (the last event says why).
  bool open_events(const std::string& id, std::optional<std::uint64_t> last_event_id,
                   std::uint64_t& seq, std::vector<StreamEvent>& out);
  bool next_events(const std::string& id, std::uint64_t& seq, std::chrono::milliseconds wait,
                   std::vector<StreamEvent>& out);

  std::size_t queue_depth() const;
  std::size_t running() const;  // on this node

  // WorkSource
  Task take(bool express) override;
  void stopping() override;  // refuse new jobs, end event streams

 private:
  struct Job;  // job_entry.hpp
  using JobPtr = std::shared_ptr<Job>;

  // This node's entry when it runs the job (it answers then), else the
  // engine's record; throws 404.
  EngineJob find(const std::string& id, JobPtr& here) const;
  // Its status body; `live`: a followed job's relayed progress.
  static nlohmann::json view_of(const EngineJob&, Progress live = {});
  bool accepting() const;
  // A status body of a listing: this node's entry while it runs it.
  nlohmann::json listed(const EngineJob&) const;  // under mu_

  // job_runs.cpp
  void execute(const JobPtr&, const Stop&);
  void record_end(const JobPtr&, JobEnd, double seconds);
  void put_back(const JobPtr&, double seconds);
  void ended_here(const JobPtr&);  // under mu_: the run is over (the entry stays for streams)

  // EngineListener
  void cancel_heard(const std::string& id) override;
  void lease_lost(std::int64_t token) override;
  void relayed(const std::string& channel, const std::string& payload) override;

  // job_events.cpp. Events of this node's runs, for the streams on other
  // nodes that watch them (watchers_): queued under mu_ as the ring numbers
  // them, so the outbox keeps the ring's order (a replay before the live
  // events after it), and sent in batches by publish_loop. Nothing when
  // nobody watches.
  JobPtr follow(const std::string& id);  // under mu_: the entry a stream follows
  // `opening`: the stream's first call, with its Last-Event-ID if any.
  bool followed_events(const JobPtr&, const std::string& id, std::uint64_t& seq,
                       std::optional<std::optional<std::uint64_t>> opening,
                       std::chrono::milliseconds wait, std::vector<StreamEvent>& out);
  void publish(const Job&, std::uint64_t seq, EventKind, const nlohmann::json& data,
               bool replay = false);                          // under mu_
  void publish_end(const std::string& id, std::int64_t run);  // under mu_
  void publish_loop();
  void watch_heard(const std::string& payload);  // "<job> <node>" on kWatchChannel
  void relay_heard(const std::string& payload);  // an owner's events into a followed job's ring

  // Results being read, by job id: concurrent readers of one result share
  // one recomputation and one copy in memory.
  struct Expansion {
    std::mutex mu;
    std::weak_ptr<const SolveResult> value;
    bool gradient_norm_known = true;
  };
  mutable std::mutex expansions_mu_;
  mutable std::map<std::string, std::weak_ptr<Expansion>> expansions_;

  Engine& engine_;
  Metrics& metrics_;
  const JobServiceOptions options_;

  mutable std::mutex mu_;
  mutable std::condition_variable cv_events_;  // any job here changed
  // The jobs this node runs, and those its streams follow.
  std::map<std::string, JobPtr> jobs_;
  std::size_t running_ = 0;
  std::set<std::string> cancel_asked_;  // cancels of jobs claimed here before take() has them
  bool accepting_ = true;
  bool stop_streams_ = false;
  // A claim that found no job: the engine's work count then, and when, per
  // lane; the next claim waits for the count to move (or kClaimPoll).
  struct Idle {
    std::uint64_t epoch = ~std::uint64_t{0};
    std::chrono::steady_clock::time_point at{};
  } idle_[2];
  // The other nodes' watches heard on kWatchChannel: job id -> node -> the
  // watch's expiry. Kept for any job (one claimed later is relayed from its
  // start).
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
  void send(Outgoing);    // into the outbox, the publisher started
  std::mutex outbox_mu_;  // taken inside mu_, never the other way round
  std::condition_variable cv_outbox_;
  std::vector<Outgoing> outbox_;
  bool stop_publish_ = false;  // under outbox_mu_
  std::thread publisher_;      // started by the first watch heard
};

}  // namespace otoc::server
