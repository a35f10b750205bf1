// One job as the service holds it in memory: a run of this node's, or a job
// its event streams follow (a run elsewhere relays into its ring). Guarded
// by the service's mutex, but for the flags a running solve polls.
#pragma once

#include <atomic>
#include <chrono>
#include <optional>
#include <string>

#include "event_ring.hpp"
#include "job.hpp"
#include "job_view.hpp"
#include "jobs.hpp"
#include "otoc/spec.hpp"

namespace otoc::server {

struct JobService::Job {
  JobRecord record;                 // as this node last knew it
  std::optional<ProblemSpec> spec;  // while it runs here: what the worker solves
  Progress live;                    // K, and the running solve's restarts and iterate
  EventRing events;
  // While it runs here: the lease that fences its writes, a DELETE, and
  // the lease lost to another node (the solve stops, writing nothing).
  std::int64_t token = 0;
  bool here = false;
  std::atomic<bool> cancel{false}, lost{false};
  // Followed: the last stream's call and its last keepalive to the owner;
  // the owner said the run ended; the run (lease token) and the owner's
  // ring number of the last event relayed into this ring.
  std::chrono::steady_clock::time_point used{}, asked{};
  bool remote_ended = false;
  std::int64_t remote_run = 0;
  std::uint64_t remote_seq = 0;

  nlohmann::json view() const { return status_json(record, live, cancel); }

  // Polls far outnumber changes: the serialised view is kept until one of
  // the things it shows changes. Every change of progress pushes an event
  // or changes the status; a cancel request only flips its flag, a PATCH
  // only the annotation.
  const std::string& view_text() {
    if (cached_seq_ != events.last_seq() || cached_status_ != record.status ||
        cached_cancel_ != cancel || cached_annotation_ != record.annotation) {
      cached_text_ = dump(view());
      cached_seq_ = events.last_seq();
      cached_status_ = record.status;
      cached_cancel_ = cancel;
      cached_annotation_ = record.annotation;
    }
    return cached_text_;
  }

 private:
  std::string cached_text_;
  std::uint64_t cached_seq_ = ~0ull;
  JobStatus cached_status_ = JobStatus::queued;
  bool cached_cancel_ = false;
  JobAnnotation cached_annotation_;
};

}  // namespace otoc::server
