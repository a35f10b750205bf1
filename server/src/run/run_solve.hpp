// One job's solve, as a pure function: spec and hooks in, outcome out. No
// threads, no store, no clock of its own, so every way a job can end is
// testable by calling it.
#pragma once

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "job.hpp"
#include "otoc/codec/sweep.hpp"
#include "otoc/result.hpp"
#include "otoc/spec.hpp"
#include "otoc/validate.hpp"

namespace otoc::server {

// Why the service wants a running solve to stop: the client cancelled the
// job, shutdown's grace period is over (the job goes back to the queue), or
// the job has run for as long as the server allows (it fails, type timeout,
// keeping its best control so far).
enum class StopRequest { none, cancel, preempt, timeout };

// A run's stop hook: `asked` first (cancel, preempt), then the deadline
// `timeout` after this call (timeout; 0 = none). Jobs and sweep points
// alike stop on it.
std::function<StopRequest()> with_deadline(std::function<StopRequest()> asked,
                                           std::chrono::milliseconds timeout);

struct RunHooks {
  std::function<void(const IterationRecord&)> on_iteration;
  std::function<void(const Trajectory&)> on_initial_states;  // SolveHooks::on_initial_states
  std::function<void(const Restart&)> on_restart;
  // Polled as often as the core polls SolveHooks::cancel_requested: before
  // every iteration and between the passes of one.
  std::function<StopRequest()> stop_requested;
  // A multi-start's threads at most (solve_threads(); 0 = as the spec says):
  // a job gets its worker's share of the machine, never 256 threads.
  unsigned max_threads = 0;
};

// What a solve costs, in grid-interval passes (the core's estimate_cost():
// N intervals times the K + 1 iterates' passes, per start). The express
// lane compares this, admission too (budget.hpp); it is what the solver's
// time grows with (on two cores, 1e6 of work at N = 10^6 is about 1.4 s).
double estimated_work(const ProblemSpec&);

// A job that ended: succeeded, failed or cancelled.
struct JobEnd {
  JobStatus status = JobStatus::failed;
  std::optional<JobSummary> summary;            // when the solve has a solution
  std::optional<JobError> error;                // failed
  std::shared_ptr<const SolveResult> solution;  // the result; null when there is none
  int restarts = 0;                             // of this solve (coordinates auto falling back)
};

// Interrupted by shutdown: nothing ended, the job is to be solved again.
struct Preempted {};

using SolveOutcome = std::variant<JobEnd, Preempted>;

SolveOutcome run_solve(const ProblemSpec&, const RunHooks&);

// How a solve that returned maps to a job's end (run_solve's second half):
// a breakdown at u_0 fails with error type breakdown; a breakdown later
// still has a solution, the last sound iterate, and succeeds.
SolveOutcome outcome_of(const ProblemSpec&, SolveResult, int restarts, StopRequest stopped_by);

// A sweep's point, solved by the codec as `otoc sweep` solves it (so the
// service's table is the CLI's, bit for bit), stopped as a job is: on cancel
// there is nothing to keep; preempted, it is solved again later; at the
// deadline it fails ("timeout: ..." naming `timeout`) with its best
// control's summary. A solve that throws is a failed row, never an error
// of the service.
struct PointEnd {
  nlohmann::ordered_json row;
  std::string result;  // keep = full and a solution: the whole result
  bool ok = false;
};
struct Cancelled {};
using PointOutcome = std::variant<PointEnd, Cancelled, Preempted>;

PointOutcome run_point(const codec::Sweep&, std::size_t index,
                       const std::function<StopRequest()>& stop_requested,
                       std::chrono::milliseconds timeout, unsigned max_threads = 0);

}  // namespace otoc::server
