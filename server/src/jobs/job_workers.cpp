// The job service's workers (a queued job through run_solve to its end, the
// store first and then memory), retention, and shutdown.
#include <malloc.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cstdio>

#include <spdlog/spdlog.h>

#include "ids.hpp"
#include "job_entry.hpp"
#include "jobs.hpp"
#include "otoc/codec/codec.hpp"

namespace otoc::server {

namespace {

// Solves are background work: on a small machine the HTTP threads should win
// the CPU when both want it, so polls stay fast while a solve runs.
void lower_thread_priority() {
  auto tid = static_cast<id_t>(::syscall(SYS_gettid));
  ::setpriority(PRIO_PROCESS, tid, 10);
}

}  // namespace

void JobService::worker_loop(bool express) {
  lower_thread_priority();
  IdleQueue idle;
  for (;;) {
    bool point = false;
    JobPtr job = cluster_ ? cluster_take_next(point, idle, express) : take_next(point, express);
    if (point) {  // counted as running, so that shutdown's grace waits for it
      {
        std::lock_guard lock(mu_);
        ++points_running_;
      }
      points_->run_point(preempt_points_);
      {
        std::lock_guard lock(mu_);
        --points_running_;
      }
      cv_idle_.notify_all();
      continue;
    }
    if (!job) return;
    spdlog::info("job {} running (attempt {})", job->record.id, job->record.attempts);
    if (!cluster_) {  // a cluster's claim recorded it
      try {
        store_.mark_running(job->record.id, job->record.started_ms);
      } catch (const std::exception& e) {
        spdlog::error("job {}: cannot record start: {}", job->record.id, e.what());
      }
    }
    execute(job);
  }
}

void JobService::wake_workers() {
  { std::lock_guard lock(mu_); }  // a worker between its check and its wait is waiting now
  cv_work_.notify_all();
}

bool JobService::express_job_queued() const {
  for (const auto& id : queue_)
    if (auto it = jobs_.find(id); it != jobs_.end() && it->second->work <= options_.express_work)
      return true;
  return false;
}

JobService::JobPtr JobService::take_next(bool& point, bool express) {
  JobPtr job;
  {
    std::unique_lock lock(mu_);
    while (!job) {
      if (express) {
        cv_work_.wait(lock, [&] { return stop_workers_ || express_job_queued(); });
        if (stop_workers_) return nullptr;
        for (auto q = queue_.begin(); q != queue_.end(); ++q) {
          auto it = jobs_.find(*q);
          if (it != jobs_.end() && it->second->work <= options_.express_work) {
            job = it->second;
            queue_.erase(q);
            break;
          }
        }
        continue;
      }
      cv_work_.wait(lock, [&] {
        return stop_workers_ || !queue_.empty() || (points_ && points_->has_point());
      });
      if (stop_workers_) return nullptr;  // what is still queued stays queued in the store
      if (queue_.empty()) {               // jobs first: a point only when no job waits
        point = true;
        return nullptr;
      }
      auto it = jobs_.find(queue_.front());
      queue_.pop_front();
      if (it != jobs_.end() && it->second->record.status == JobStatus::queued) job = it->second;
    }
    auto& r = job->record;
    r.status = JobStatus::running;
    r.started_ms = now_ms();
    r.attempts += 1;
    ++running_;
    job->events.push(EventKind::status, job->view());
  }
  cv_events_.notify_all();
  return job;
}

void JobService::execute(const JobPtr& job) {
  // Every hook takes the lock for as long as it takes to note the change, so
  // pollers and streams see the same order: a restart (which clears the
  // iterate) before the new attempt's first iteration.
  RunHooks hooks;
  hooks.on_iteration = [&](const IterationRecord& rec) {
    nlohmann::json data = codec::to_json(rec);
    {
      std::lock_guard lock(mu_);
      job->live.iterate = rec;
      const auto seq = job->events.push(EventKind::iteration, data);
      if (cluster_) publish(*job, seq, EventKind::iteration, data);  // for other nodes' streams
    }
    cv_events_.notify_all();
  };
  hooks.on_restart = [&](const Restart& restart) {
    nlohmann::json data = codec::to_json(restart);
    {
      std::lock_guard lock(mu_);
      job->live.iterate.reset();
      ++job->live.restarts;
      const auto seq = job->events.push(EventKind::restart, data);
      if (cluster_) publish(*job, seq, EventKind::restart, data);
    }
    cv_events_.notify_all();
  };
  const auto t0 = std::chrono::steady_clock::now();
  const auto timeout = options_.job_timeout;
  hooks.stop_requested = with_deadline(
      [&] {
        if (job->cancel) return StopRequest::cancel;
        if (job->preempt || job->lost) return StopRequest::preempt;
        return StopRequest::none;
      },
      timeout);
  hooks.max_threads = options_.budget.solve_threads;

  SolveOutcome outcome = run_solve(*job->spec, hooks);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (auto* end = std::get_if<JobEnd>(&outcome)) {
    if (end->error && end->error->type == JobErrorType::timeout) {
      char limit[48];
      std::snprintf(limit, sizeof limit, " (--job-timeout %g s)", double(timeout.count()) / 1000);
      end->error->detail += limit;
    }
    record_end(job, std::move(*end), seconds);
  } else
    put_back(job, seconds);
  cv_events_.notify_all();
  cv_idle_.notify_all();
  janitor_.nudge();
}

void JobService::record_end(const JobPtr& job, JobEnd end, double seconds) {
  // The store first, then memory: a client that sees the new status can
  // fetch the result.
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
    if (cluster_) {
      job->ending = true;
      // Fenced: a node whose lease was taken over writes nothing.
      written =
          cluster_->finish(row, end.solution ? compact(*end.solution) : StoredResult{}, job->token);
      if (!written)
        spdlog::warn("job {}: its lease was lost before it ended; this run's end is discarded",
                     row.id);
    } else {
      store_.finish(row, end.solution ? compact(*end.solution) : StoredResult{});
    }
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
    std::lock_guard lock(mu_);
    job->record = row;
    job->spec.reset();
    --running_;
    // With a cluster the database answers for it from now on (streams
    // waiting on it see it finished first, through their own pointer).
    if (cluster_) {
      jobs_.erase(row.id);
      publish_end(row.id, job->token);  // watchers elsewhere read the end from the store
    }
  }
  janitor_.nudge();
  if (row.error)
    spdlog::warn("job {} failed after {:.3f} s: {}: {}", row.id, seconds, name(row.error->type),
                 row.error->detail);
  else
    spdlog::info("job {} {} in {:.3f} s (J = {})", row.id, name(row.status), seconds,
                 row.summary ? row.summary->solve.J : 0.0);
}

void JobService::put_back(const JobPtr& job, double seconds) {
  const std::string id = job->record.id;
  if (cluster_) {
    // Lost: another node has it now. Otherwise queued again for any node.
    bool queued = false;
    try {
      queued = !job->lost && cluster_->requeue(id, job->token);
    } catch (const std::exception& e) {
      spdlog::error("job {}: cannot re-queue it (its lease expires, then a rescue does): {}", id,
                    e.what());
    }
    {
      std::lock_guard lock(mu_);
      jobs_.erase(id);
      --running_;
      publish_end(id, job->token);
    }
    spdlog::info("job {} stopped after {:.3f} s ({})", id, seconds,
                 job->lost ? "its lease was lost"
                 : queued  ? "left queued"
                           : "lease expiring");
    return;
  }
  try {
    store_.requeue(id);
  } catch (const std::exception& e) {
    spdlog::error("job {}: cannot re-queue it: {}", id, e.what());
  }
  {
    std::lock_guard lock(mu_);
    job->record.status = JobStatus::queued;
    job->record.started_ms = 0;
    job->live.iterate.reset();
    job->live.restarts = 0;
    --running_;
  }
  spdlog::info("job {} interrupted by shutdown after {:.3f} s; left queued", id, seconds);
}

void JobService::prune() {
  if (cluster_ || !options_.retention.enabled()) return;  // a cluster's housekeeping prunes
  std::vector<std::string> doomed;
  {
    std::lock_guard lock(mu_);
    std::vector<FinishedJob> finished;
    for (auto it = jobs_.rbegin(); it != jobs_.rend(); ++it)  // newest first
      if (is_finished(it->second->record.status))
        finished.push_back({it->first, it->second->record.finished_ms});
    doomed = jobs_to_prune(finished, options_.retention, now_ms());
    for (const auto& id : doomed) {
      auto it = jobs_.find(id);
      if (!it->second->record.idempotency_key.empty())
        keys_.forget(it->second->record.idempotency_key);
      jobs_.erase(it);
    }
  }
  if (doomed.empty()) return;
  cv_events_.notify_all();
  try {
    store_.remove(doomed);
    spdlog::info("retention: pruned {} finished job(s)", doomed.size());
  } catch (const std::exception& e) {
    spdlog::error("retention: cannot prune: {}", e.what());
  }
}

void JobService::shutdown(std::chrono::milliseconds grace) {
  std::unique_lock lock(mu_);
  if (shut_down_) return;  // already done
  accepting_ = false;
  stop_streams_ = true;
  stop_workers_ = true;  // take no new jobs; queued ones stay queued in the store
  cv_work_.notify_all();
  cv_events_.notify_all();
  if (running_ + points_running_ > 0) {
    spdlog::info("shutdown: waiting up to {:.1f} s for {} running job(s) and {} sweep point(s)",
                 double(grace.count()) / 1000, running_, points_running_);
    if (!cv_idle_.wait_for(lock, grace, [&] { return running_ + points_running_ == 0; })) {
      spdlog::warn(
          "shutdown: grace period over; interrupting {} job(s) and {} sweep point(s), they stay "
          "queued",
          running_, points_running_);
      for (auto& [id, job] : jobs_)
        if (job->record.status == JobStatus::running) job->preempt = true;
      preempt_points_ = true;
    }
  }
  shut_down_ = true;
  lock.unlock();
  for (auto& t : workers_) t.join();  // a preempted solve stops within one iteration
  workers_.clear();
  janitor_.stop();
  if (cluster_) {
    cluster_stop();
    spdlog::info("shutdown: node {} left the cluster", cluster_->options().node_id);
    return;
  }
  std::size_t queued = 0;
  {
    std::lock_guard relock(mu_);
    for (const auto& [id, job] : jobs_) queued += job->record.status == JobStatus::queued;
  }
  spdlog::info("shutdown: {} job(s) left queued for the next start", queued);
}

}  // namespace otoc::server
