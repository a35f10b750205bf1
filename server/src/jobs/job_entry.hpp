// One job as the service holds it in memory, shared by jobs.cpp and
// job_workers.cpp. Guarded by the service's mutex, but for the two flags a
// running solve polls.
#pragma once

#include <atomic>
#include <optional>
#include <string>

#include "event_ring.hpp"
#include "job.hpp"
#include "job_view.hpp"
#include "jobs.hpp"
#include "otoc/spec.hpp"

namespace otoc::server {

struct JobService::Job {
  JobRecord record;
  std::optional<ProblemSpec> spec;  // until it has finished: what a worker solves
  Progress live;                    // K, and the running solve's restarts and iterate
  double work = 0;                  // estimated_work() of the spec, while it has one
  EventRing events;
  std::atomic<bool> cancel{false};   // DELETE while running
  std::atomic<bool> preempt{false};  // shutdown's grace is over: stop and re-queue
  // With a Cluster: the lease this run holds, and whether it was lost (the
  // job was rescued by another node): the solve stops, writing nothing.
  std::int64_t token = 0;
  std::atomic<bool> lost{false};
  std::atomic<bool> ending{false};  // its end is being written: a heartbeat may miss it
  // A watched job of another node (a shadow entry): its owner said the run
  // ended; the run (lease token) and the owner's ring number of the last
  // event relayed into this ring, to drop what it already has.
  bool remote_ended = false;
  std::int64_t remote_run = 0;
  std::uint64_t remote_seq = 0;

  nlohmann::json view() const { return status_json(record, live, cancel); }

  // Polls far outnumber changes: the serialised view is kept until one of
  // the things it shows changes. Every change of progress pushes an event
  // or changes the status; a cancel request only flips its flag.
  const std::string& view_text() {
    if (cached_seq_ != events.last_seq() || cached_status_ != record.status ||
        cached_cancel_ != cancel) {
      cached_text_ = dump(view());
      cached_seq_ = events.last_seq();
      cached_status_ = record.status;
      cached_cancel_ = cancel;
    }
    return cached_text_;
  }

 private:
  std::string cached_text_;
  std::uint64_t cached_seq_ = ~0ull;
  JobStatus cached_status_ = JobStatus::queued;
  bool cached_cancel_ = false;
};

}  // namespace otoc::server
