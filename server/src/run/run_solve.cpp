#include "run_solve.hpp"

#include <algorithm>
#include <cstdio>

#include "otoc/codec/codec.hpp"
#include "otoc/cost.hpp"
#include "otoc/solver.hpp"

namespace otoc::server {

using nlohmann::json;

std::function<StopRequest()> with_deadline(std::function<StopRequest()> asked,
                                           std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  return [asked = std::move(asked), timeout, deadline] {
    if (const StopRequest r = asked ? asked() : StopRequest::none; r != StopRequest::none) return r;
    if (timeout.count() > 0 && std::chrono::steady_clock::now() >= deadline)
      return StopRequest::timeout;
    return StopRequest::none;
  };
}

double estimated_work(const ProblemSpec& spec) { return estimate_cost(spec).work; }

SolveOutcome outcome_of(const ProblemSpec& spec, SolveResult res, int restarts,
                        StopRequest stopped_by) {
  JobEnd end;
  end.restarts = restarts;
  if (!res.has_solution() && res.status == SolveStatus::cancelled) {
    // Stopped inside u_0's own passes (the core polls inside every pass):
    // nothing to keep. Cancelled it is a cancelled job without a result, as
    // one cancelled while queued; timed out it fails without one.
    switch (stopped_by) {
      case StopRequest::preempt: return Preempted{};
      case StopRequest::timeout:
        end.status = JobStatus::failed;
        end.error = JobError{JobErrorType::timeout,
                             "the solve reached the server's time limit for a job before its "
                             "first iterate; there is no result",
                             {}};
        return end;
      case StopRequest::cancel:
      case StopRequest::none: end.status = JobStatus::cancelled; return end;
    }
  }
  if (!res.has_solution()) {
    end.status = JobStatus::failed;
    end.error = res.status == SolveStatus::breakdown
                    ? JobError{JobErrorType::breakdown, res.breakdown, {}}
                    : JobError{JobErrorType::solver_error,
                               std::string("the solver stopped (") + name(res.status) +
                                   ") without an iterate",
                               {}};
    return end;
  }
  if (res.status == SolveStatus::cancelled && stopped_by == StopRequest::preempt)
    return Preempted{};
  const bool stopped = res.status == SolveStatus::cancelled;
  end.status = stopped ? JobStatus::cancelled : JobStatus::succeeded;
  if (stopped && stopped_by == StopRequest::timeout) {
    // Stopped by this service's clock, not by a cancel: the result says so,
    // and its verdict is judged again on that status.
    mark_time_limit(spec.solver, res);
    end.status = JobStatus::failed;
    end.error = JobError{JobErrorType::timeout,
                         "the solve reached the server's time limit for a job after " +
                             std::to_string(res.iterations_done()) +
                             " iteration(s); the result holds its best control so far",
                         {}};
  }
  end.summary = JobSummary::of(spec, res);
  end.solution = std::make_shared<const SolveResult>(std::move(res));
  return end;
}

SolveOutcome run_solve(const ProblemSpec& spec, const RunHooks& hooks) {
  int restarts = 0;
  // The first answer that was not `none`: the solver stops on it, and it
  // says whether the job was cancelled or only interrupted.
  StopRequest stopped_by = StopRequest::none;
  SolveHooks solve_hooks;
  solve_hooks.on_iteration = hooks.on_iteration;
  solve_hooks.on_initial_states = hooks.on_initial_states;
  solve_hooks.on_restart = [&](const Restart& r) {
    ++restarts;
    if (hooks.on_restart) hooks.on_restart(r);
  };
  solve_hooks.cancel_requested = [&] {
    if (stopped_by == StopRequest::none && hooks.stop_requested)
      stopped_by = hooks.stop_requested();
    return stopped_by != StopRequest::none;
  };
  // Preempted, the job is solved again: its stopped result is not kept.
  solve_hooks.discard_stopped = [&] { return stopped_by == StopRequest::preempt; };
  try {
    // The thread cap changes no number: a multi-start's outcome does not
    // depend on its threads.
    std::optional<ProblemSpec> capped;
    if (hooks.max_threads > 0 && !spec.solver.starts.empty() &&
        solve_threads(spec.solver) > hooks.max_threads) {
      capped = spec;
      capped->solver.threads = static_cast<int>(hooks.max_threads);
    }
    SolveResult res = solve(capped ? *capped : spec, solve_hooks);  // before reading what it set
    return outcome_of(spec, std::move(res), restarts, stopped_by);
  } catch (const InvalidSpec& e) {
    JobEnd end;
    end.error = JobError{JobErrorType::invalid_spec, e.what(), e.errors()};
    end.restarts = restarts;
    return end;
  } catch (const std::exception& e) {
    JobEnd end;
    end.error = JobError{JobErrorType::solver_error, e.what(), {}};
    end.restarts = restarts;
    return end;
  }
}

PointOutcome run_point(const codec::Sweep& sweep, std::size_t index,
                       const std::function<StopRequest()>& stop_requested,
                       std::chrono::milliseconds timeout, unsigned max_threads) {
  StopRequest stopped_by = StopRequest::none;  // the first answer that was not `none`
  SolveHooks hooks;
  hooks.cancel_requested = [&] {
    if (stopped_by == StopRequest::none && stop_requested) stopped_by = stop_requested();
    return stopped_by != StopRequest::none;
  };
  // Cancelled or preempted, the point's result is not kept (a timed-out
  // point keeps its best control's summary).
  hooks.discard_stopped = [&] {
    return stopped_by == StopRequest::cancel || stopped_by == StopRequest::preempt;
  };
  PointEnd out;
  try {
    codec::SolvedPoint solved = codec::solve_point(
        sweep, index, hooks, max_threads, [&] { return stopped_by == StopRequest::timeout; });
    if (stopped_by == StopRequest::preempt) return Preempted{};
    if (stopped_by == StopRequest::cancel) return Cancelled{};
    const bool timed_out = stopped_by == StopRequest::timeout;
    out.ok = solved.succeeded() && !timed_out;
    if (solved.result) out.result = dump(*solved.result);
    out.row = std::move(solved.row);
    if (timed_out) {
      // The summary columns hold the best control so far, if it had one.
      char text[200];
      std::snprintf(text, sizeof text,
                    "timeout: the point reached the server's time limit for a job "
                    "(--job-timeout %g s)%s",
                    double(timeout.count()) / 1000,
                    out.row["J"].is_null() ? " before its first iterate"
                                           : "; its summary is its best control so far");
      out.row["status"] = "failed";
      out.row["error"] = text;
    }
  } catch (const std::exception& e) {
    out.row = codec::point_row(sweep, index, {std::nullopt, e.what()});
  }
  return out;
}

}  // namespace otoc::server
