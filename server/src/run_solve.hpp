// One job's solve, as a pure function: spec and hooks in, outcome out. No
// threads, no store, no clock of its own, so every way a job can end is
// testable by calling it.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <variant>

#include "job.hpp"
#include "otoc/result.hpp"
#include "otoc/spec.hpp"

namespace otoc::server {

// Why the service wants a running solve to stop: the client cancelled the
// job, or shutdown's grace period is over (the job goes back to the queue).
enum class StopRequest { none, cancel, preempt };

struct RunHooks {
  std::function<void(const IterationRecord&)> on_iteration;
  std::function<void(const Restart&)> on_restart;
  std::function<StopRequest()> stop_requested;  // polled before every iteration
};

// A job that ended: succeeded, failed or cancelled.
struct JobEnd {
  JobStatus status = JobStatus::failed;
  std::optional<JobSummary> summary;  // when the solve has a solution
  std::optional<JobError> error;      // failed
  std::string result_json;            // the result document; empty when there is none
  int restarts = 0;                   // of this solve (coordinates auto falling back)
};

// Interrupted by shutdown: nothing ended, the job is to be solved again.
struct Preempted {};

using SolveOutcome = std::variant<JobEnd, Preempted>;

SolveOutcome run_solve(const ProblemSpec&, const RunHooks&);

// How a solve that returned maps to a job's end (run_solve's second half):
// a breakdown at u_0 fails with error type breakdown; a breakdown later
// still has a solution, the last sound iterate, and succeeds.
SolveOutcome outcome_of(const ProblemSpec&, const SolveResult&, int restarts,
                        StopRequest stopped_by);

}  // namespace otoc::server
