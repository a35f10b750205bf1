// The job service as a work source: a job claimed from the engine, through
// run_solve to its end, written under the run's lease (the engine first,
// then memory), or queued again when it was interrupted; and what the
// engine hears of this node's runs (a cancel asked elsewhere, a lost lease).
#include <malloc.h>

#include <cstdio>

#include <spdlog/spdlog.h>

#include "ids.hpp"
#include "job_entry.hpp"
#include "jobs.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/cost.hpp"

namespace otoc::server {

namespace {

using Clock = std::chrono::steady_clock;

// After a claim found no job, the next waits for the engine's work count to
// move (every job queued anywhere moves it) or this long (a signal missed):
// a sweep point then goes next without a claim's round trip, which on
// PostgreSQL costs more than a short point.
constexpr auto kClaimPoll = std::chrono::milliseconds(1500);

}  // namespace

Task JobService::take(bool express) {
  Idle& idle = idle_[express ? 1 : 0];
  for (;;) {
    const auto epoch = engine_.work_epoch();
    {
      std::lock_guard lock(mu_);
      if (idle.epoch == epoch && Clock::now() - idle.at < kClaimPoll) return {};
    }
    std::optional<Claimed> claimed;
    try {
      claimed = engine_.claim(express ? options_.express_work : 0);
    } catch (const std::exception& e) {
      spdlog::warn("cannot claim a job: {}", e.what());
      return {};
    }
    if (!claimed) {
      std::lock_guard lock(mu_);
      idle = {epoch, Clock::now()};
      return {};
    }
    std::optional<ProblemSpec> spec;
    try {
      spec = codec::parse_problem(nlohmann::json::parse(claimed->record.spec));
    } catch (const std::exception& e) {
      // Cannot happen with specs this version accepted; say so rather than loop.
      JobRecord r = claimed->record;
      r.status = JobStatus::failed;
      r.finished_ms = now_ms();
      r.error = JobError{JobErrorType::invalid_stored_spec, e.what(), {}};
      {
        std::lock_guard lock(mu_);
        cancel_asked_.erase(r.id);
      }
      try {
        engine_.finish(r, {}, claimed->token);
      } catch (const std::exception& write) {
        spdlog::error("job {}: cannot store its end: {}", r.id, write.what());
      }
      continue;
    }
    JobPtr job;
    {
      std::lock_guard lock(mu_);
      // A stream here may follow it already: the run feeds that ring.
      auto& entry = jobs_[claimed->record.id];
      if (!entry) entry = std::make_shared<Job>();
      job = entry;
      job->record = std::move(claimed->record);
      job->spec = std::move(spec);
      job->live = {job->spec->solver.iterations, 0, std::nullopt};
      job->token = claimed->token;
      job->here = true;
      // A DELETE between the claim and here found no entry to flag.
      job->cancel = claimed->cancel_requested || cancel_asked_.erase(job->record.id) > 0;
      job->lost = false;
      ++running_;
      nlohmann::json view = job->view();
      // Relayed at once to the nodes already watching it (heard while it was queued).
      publish(*job, job->events.push(EventKind::status, view), EventKind::status, view);
    }
    cv_events_.notify_all();
    spdlog::info("job {} running (attempt {})", job->record.id, job->record.attempts);
    // Written out before it runs: should the solve take the process down,
    // the log names the job.
    spdlog::default_logger()->flush();
    // Its memory is held from the claim, before any reader sees it running.
    auto held = options_.budget.hold_memory(
        estimate_cost(*job->spec, options_.budget.solve_threads).peak_bytes);
    return [this, job, held](const Stop& stop) { execute(job, stop); };
  }
}

void JobService::execute(const JobPtr& job, const Stop& stop) {
  // Every hook takes the lock for as long as it takes to note the change, so
  // pollers and streams see the same order: a restart (which clears the
  // iterate) before the new attempt's first iteration.
  RunHooks hooks;
  auto emit = [&](EventKind kind, nlohmann::json data, auto&& note) {
    {
      std::lock_guard lock(mu_);
      note(job->live);
      publish(*job, job->events.push(kind, data), kind, data);
    }
    cv_events_.notify_all();
  };
  hooks.on_iteration = [&](const IterationRecord& rec) {
    emit(EventKind::iteration, codec::to_json(rec), [&](Progress& p) { p.iterate = rec; });
  };
  // u_0's states, for a stream to draw before the result. Too large to relay
  // to another node's streams (publish_loop leaves it out), which draw the
  // result only.
  hooks.on_initial_states = [&](const Trajectory& states) {
    emit(EventKind::states, codec::to_json(states), [](Progress&) {});
  };
  hooks.on_restart = [&](const Restart& restart) {
    emit(EventKind::restart, codec::to_json(restart), [](Progress& p) {
      p.iterate.reset();
      ++p.restarts;
    });
  };
  hooks.stop_requested = [&] {
    if (job->cancel) return StopRequest::cancel;
    if (job->lost) return StopRequest::preempt;  // another node runs it now
    return stop.asked();
  };
  hooks.max_threads = options_.budget.solve_threads;
  const auto t0 = Clock::now();
  SolveOutcome outcome = run_solve(*job->spec, hooks);
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  if (auto* end = std::get_if<JobEnd>(&outcome)) {
    if (end->error && end->error->type == JobErrorType::timeout) {
      char limit[48];
      std::snprintf(limit, sizeof limit, " (--job-timeout %g s)",
                    double(stop.timeout.count()) / 1000);
      end->error->detail += limit;
    }
    record_end(job, std::move(*end), seconds);
  } else {
    put_back(job, seconds);
  }
  cv_events_.notify_all();
}

void JobService::record_end(const JobPtr& job, JobEnd end, double seconds) {
  JobRecord row;
  {
    std::lock_guard lock(mu_);
    row = job->record;
  }
  row.status = end.status;
  row.finished_ms = now_ms();
  row.summary = std::move(end.summary);
  row.error = std::move(end.error);
  row.restarts = end.restarts;
  bool written = true;
  try {
    // Fenced: a node whose lease was taken over writes nothing.
    written =
        engine_.finish(row, end.solution ? compact(*end.solution) : StoredResult{}, job->token);
    if (!written)
      spdlog::warn("job {}: its lease was lost before it ended; this run's end is discarded",
                   row.id);
  } catch (const std::exception& e) {
    spdlog::error("job {}: cannot store its end: {}", row.id, e.what());
  }
  // Only the compact form is kept: a large solve's arrays go back to the
  // system now, not at some later allocation.
  const bool large = end.solution && end.solution->u.size() > 100'000;
  end.solution.reset();
  if (large) ::malloc_trim(0);
  if (written) metrics_.finished(row.status, seconds);
  {
    // The engine first, then memory: a client that sees the new status can
    // fetch the result. A run whose lease was lost shows what the engine says.
    // An annotation written meanwhile (PATCH) is the entry's, not the run's.
    std::lock_guard lock(mu_);
    if (written) {
      JobAnnotation annotation = std::move(job->record.annotation);
      job->record = row;
      job->record.annotation = std::move(annotation);
    }
    ended_here(job);
  }
  if (row.error)
    spdlog::warn("job {} failed after {:.3f} s: {}: {}", row.id, seconds, name(row.error->type),
                 row.error->detail);
  else
    spdlog::info("job {} {} in {:.3f} s (J = {})", row.id, name(row.status), seconds,
                 row.summary ? row.summary->solve.J : 0.0);
}

void JobService::put_back(const JobPtr& job, double seconds) {
  const std::string id = job->record.id;
  // Lost: another node has it now. Otherwise queued again, for any node.
  bool queued = false;
  try {
    queued = !job->lost && engine_.requeue(id, job->token);
  } catch (const std::exception& e) {
    spdlog::error("job {}: cannot re-queue it (its lease expires, then a rescue does): {}", id,
                  e.what());
  }
  {
    std::lock_guard lock(mu_);
    if (queued) {
      job->record.status = JobStatus::queued;
      job->record.started_ms = 0;
      job->live = {job->live.iterations, 0, std::nullopt};
    }
    ended_here(job);
  }
  spdlog::info("job {} stopped after {:.3f} s ({})", id, seconds,
               job->lost ? "its lease was lost"
               : queued  ? "left queued"
                         : "lease expiring");
}

void JobService::ended_here(const JobPtr& job) {
  publish_end(job->record.id, job->token);  // watchers elsewhere read the end from the engine
  job->here = false;
  job->token = 0;
  job->spec.reset();
  --running_;
  // Entries no stream has asked about for a while: their streams are gone.
  // The one that ended here stays as long, so that a reconnect with
  // Last-Event-ID gets what it missed.
  const auto now = Clock::now();
  job->used = now;
  std::erase_if(jobs_, [&](const auto& kv) {
    return !kv.second->here && now - kv.second->used > std::chrono::seconds(30);
  });
}

void JobService::cancel_heard(const std::string& id) {
  std::lock_guard lock(mu_);
  if (auto it = jobs_.find(id); it != jobs_.end() && it->second->here) it->second->cancel = true;
}

void JobService::lease_lost(std::int64_t token) {
  std::lock_guard lock(mu_);
  for (auto& [id, job] : jobs_)
    if (job->here && job->token == token && !job->lost.exchange(true))
      spdlog::warn(
          "job {}: this node's lease was lost (rescued by another node); stopping its run, "
          "which writes nothing",
          id);
}

}  // namespace otoc::server
