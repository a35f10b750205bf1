#include "jobs.hpp"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include "errors.hpp"
#include "ids.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/solver.hpp"

namespace otoc::server {

using nlohmann::json;

namespace {

constexpr std::size_t kRecentEvents = 512;  // per job, for SSE clients that fall behind

bool finished(const std::string& status) {
  return status == "succeeded" || status == "failed" || status == "cancelled";
}

json parse_or_null(const std::string& text) {
  if (text.empty()) return nullptr;
  return json::parse(text, nullptr, false);  // a damaged column reads as discarded, not a crash
}

json nullable_time(std::int64_t ms) { return ms ? json(iso8601(ms)) : json(nullptr); }

// Solves are background work: on a small machine the HTTP threads should win
// the CPU when both want it, so polls stay fast while a solve runs.
void lower_thread_priority() {
  auto tid = static_cast<id_t>(::syscall(SYS_gettid));
  ::setpriority(PRIO_PROCESS, tid, 10);
}

std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

}  // namespace

struct JobService::Job {
  JobRow row;
  ProblemSpec spec;
  json summary, error;  // null until finished / failed
  // Latest iterate, for polls.
  bool has_progress = false;
  IterationRecord last;
  int restarts = 0;  // of the running attempt's solve (coordinates auto falling back)
  // Recent events for SSE, numbered by seq.
  std::uint64_t seq = 0;
  std::deque<std::pair<std::uint64_t, StreamEvent>> recent;
  std::atomic<bool> cancel{false};   // DELETE while running
  std::atomic<bool> preempt{false};  // shutdown grace is over: stop and re-queue
  // Polls far outnumber changes: keep the serialised status until one of
  // the things it shows changes (see status_text).
  std::string cached_text;
  std::uint64_t cached_seq = ~0ull;
  std::string cached_status;
  bool cached_cancel = false;
};

JobService::JobService(Store& store, Metrics& metrics, JobServiceOptions options)
    : store_(store), metrics_(metrics), options_(options) {}

JobService::~JobService() { shutdown(std::chrono::milliseconds(0)); }

void JobService::start() {
  std::vector<std::string> restarted;
  {
    std::lock_guard lock(mu_);
    for (auto& row : store_.load_all()) {
      auto job = std::make_shared<Job>();
      job->row = std::move(row);
      job->summary = parse_or_null(job->row.summary);
      job->error = parse_or_null(job->row.error);
      if (!finished(job->row.status)) {
        try {
          job->spec = codec::parse_problem(json::parse(job->row.spec));
        } catch (const std::exception& e) {
          // Cannot happen with specs this version accepted; say so rather than loop.
          job->row.status = "failed";
          job->row.finished_ms = now_ms();
          job->error = {{"type", "invalid-stored-spec"}, {"detail", e.what()}};
          job->row.error = dump(job->error);
          store_.finish(job->row, "");
        }
      }
      if (job->row.status == "running") restarted.push_back(job->row.id);
      if (job->row.status == "running" || job->row.status == "queued") {
        job->row.status = "queued";
        job->row.started_ms = 0;
        queue_.push_back(job->row.id);
      }
      if (!job->row.idempotency_key.empty())
        idem_[job->row.idempotency_key] = {job->row.id, job->row.request};
      jobs_[job->row.id] = job;
    }
    accepting_ = true;
  }
  for (const auto& id : restarted) {
    store_.requeue(id);
    spdlog::info("job {} re-queued: it was running when the server stopped", id);
  }
  if (!queue_.empty()) spdlog::info("{} job(s) queued from the store", queue_.size());
  for (int i = 0; i < options_.workers; ++i) workers_.emplace_back([this] { worker_loop(); });
  janitor_ = std::thread([this] { janitor_loop(); });
}

json JobService::status_json(const Job& job) const {
  const auto& r = job.row;
  json progress = {
      {"iterations", job.spec.solver.iterations}, {"restarts", job.restarts}, {"iterate", nullptr}};
  if (job.has_progress) {
    progress["iterate"] = codec::to_json(job.last);
  } else if (job.summary.is_object() && job.summary.contains("J")) {  // finished earlier
    IterationRecord last;
    last.k = job.summary.value("iterations_done", 0);
    last.J = job.summary.value("J", 0.0);
    last.theta = job.summary.value("theta", 0.0);
    progress["iterate"] = codec::to_json(last);
    progress["iterations"] = job.summary.value("iterations", job.spec.solver.iterations);
  }
  std::string self = "/api/v1/jobs/" + r.id;
  json out = {
      {"id", r.id},
      {"status", r.status},
      {"problem", r.problem},
      {"created_at", iso8601(r.created_ms)},
      {"started_at", nullable_time(r.started_ms)},
      {"finished_at", nullable_time(r.finished_ms)},
      {"attempts", r.attempts},
      {"progress", std::move(progress)},
      {"links", {{"self", self}, {"result", self + "/result"}, {"events", self + "/events"}}}};
  if (!job.summary.is_null()) out["summary"] = job.summary;
  if (!job.error.is_null()) out["error"] = job.error;
  if (r.status == "running" && job.cancel) out["cancel_requested"] = true;
  return out;
}

void JobService::push_event(Job& job, std::string name, json data) {
  ++job.seq;
  job.recent.emplace_back(job.seq,
                          StreamEvent{std::move(name), std::to_string(job.seq), std::move(data)});
  if (job.recent.size() > kRecentEvents) job.recent.pop_front();
}

Submission JobService::submit(const json& request, const ProblemSpec& spec,
                              const std::string& key) {
  std::string canonical = dump(request);  // object keys are sorted: equal bodies, equal text
  std::unique_lock lock(mu_);
  if (!accepting_) throw unavailable("shutting-down", "the server is shutting down", 5);
  if (!key.empty()) {
    if (auto it = idem_.find(key); it != idem_.end()) {
      if (it->second.request != canonical) {
        auto e =
            unprocessable("Idempotency-Key '" + key + "' was used before with a different body");
        e.extra["job_id"] = it->second.id;
        throw e;
      }
      // The first request may still be committing; answer once it has.
      std::string id = it->second.id;
      cv_events_.wait(lock, [&] { return jobs_.count(id) || !idem_.count(key); });
      if (!jobs_.count(id)) throw unavailable("retry", "the first request with this key failed", 1);
      return {status_json(*jobs_.at(id)), id, true};
    }
  }
  if (queue_.size() + reserved_ >= static_cast<std::size_t>(options_.queue_size)) {
    metrics_.rejected_full();
    throw unavailable(
        "queue-full",
        "the job queue is full (" + std::to_string(options_.queue_size) + " waiting); retry later",
        2);
  }
  ++reserved_;
  auto job = std::make_shared<Job>();
  job->spec = spec;
  auto& r = job->row;
  r.id = new_job_id();
  r.status = "queued";
  r.problem = name(spec.problem);
  r.request = canonical;
  r.spec = dump(codec::to_json(spec));
  r.idempotency_key = key;
  r.created_ms = now_ms();
  if (!key.empty()) idem_[key] = {r.id, canonical};
  lock.unlock();

  try {
    store_.insert(r);  // durable before anyone hears of the id
  } catch (...) {
    lock.lock();
    --reserved_;
    if (!key.empty()) idem_.erase(key);
    lock.unlock();
    cv_events_.notify_all();
    throw;
  }

  lock.lock();
  --reserved_;
  jobs_[r.id] = job;
  queue_.push_back(r.id);
  Submission out{status_json(*job), r.id, false};
  lock.unlock();
  cv_work_.notify_one();
  cv_events_.notify_all();
  metrics_.submitted();
  spdlog::info("job {} queued ({})", r.id, r.problem);
  return out;
}

json JobService::status(const std::string& id) const {
  std::lock_guard lock(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) throw not_found("no job with id '" + id + "'");
  return status_json(*it->second);
}

std::string JobService::status_text(const std::string& id, bool& finished_out) const {
  std::lock_guard lock(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) throw not_found("no job with id '" + id + "'");
  Job& job = *it->second;
  // Every change of status or progress bumps seq or changes status; a cancel
  // request only flips the flag.
  if (job.cached_seq != job.seq || job.cached_status != job.row.status ||
      job.cached_cancel != job.cancel) {
    job.cached_text = dump(status_json(job));
    job.cached_seq = job.seq;
    job.cached_status = job.row.status;
    job.cached_cancel = job.cancel;
  }
  finished_out = finished(job.row.status);
  return job.cached_text;
}

json JobService::list(const std::set<std::string>& statuses, std::size_t limit,
                      const std::string& cursor) const {
  std::lock_guard lock(mu_);
  json items = json::array();
  json next = nullptr;
  // Newest first: walk the id-ordered map backwards from just below the cursor.
  auto it = cursor.empty() ? jobs_.end() : jobs_.lower_bound(cursor);
  while (it != jobs_.begin()) {
    --it;
    const Job& job = *it->second;
    if (!statuses.empty() && !statuses.count(job.row.status)) continue;
    if (items.size() == limit) {
      next = items.back()["id"];
      break;
    }
    items.push_back(status_json(job));
  }
  return {{"jobs", std::move(items)}, {"next_cursor", std::move(next)}};
}

std::string JobService::result(const std::string& id) const {
  {
    std::lock_guard lock(mu_);
    auto it = jobs_.find(id);
    if (it == jobs_.end()) throw not_found("no job with id '" + id + "'");
    const auto& status = it->second->row.status;
    if (!finished(status)) {
      auto e = conflict("job " + id + " is " + status + "; its result is not ready");
      e.extra["job_status"] = status;
      e.headers.emplace_back("Retry-After", "1");
      throw e;
    }
  }
  auto text = store_.result(id);
  if (!text) throw not_found("job " + id + " ended without a result (see its error)");
  return *text;
}

std::string JobService::spec(const std::string& id) const {
  std::lock_guard lock(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) throw not_found("no job with id '" + id + "'");
  return it->second->row.spec;
}

std::pair<Removal, json> JobService::cancel_or_delete(const std::string& id) {
  std::unique_lock lock(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) throw not_found("no job with id '" + id + "'");
  auto job = it->second;
  auto& r = job->row;
  if (r.status == "queued") {
    r.status = "cancelled";
    r.finished_ms = now_ms();
    std::erase(queue_, id);
    json st = status_json(*job);
    JobRow row = r;
    lock.unlock();
    store_.finish(row, "");
    metrics_.finished("cancelled", 0);
    cv_events_.notify_all();
    spdlog::info("job {} cancelled while queued", id);
    return {Removal::cancelled, st};
  }
  if (r.status == "running") {
    job->cancel = true;  // the solver polls this before every iteration
    spdlog::info("job {} cancel requested while running", id);
    return {Removal::cancelling, status_json(*job)};
  }
  jobs_.erase(it);
  if (!r.idempotency_key.empty()) idem_.erase(r.idempotency_key);
  lock.unlock();
  cv_events_.notify_all();
  store_.remove({id});
  spdlog::info("job {} deleted", id);
  return {Removal::deleted, nullptr};
}

bool JobService::next_events(const std::string& id, std::uint64_t& seq, bool first,
                             std::chrono::milliseconds wait, std::vector<StreamEvent>& out) {
  std::unique_lock lock(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) {
    if (first) throw not_found("no job with id '" + id + "'");
    out.push_back({"deleted", "", {{"id", id}}});
    return false;
  }
  auto job = it->second;
  if (first) {
    seq = job->seq;
    out.push_back({"status", std::to_string(seq), status_json(*job)});
  } else {
    cv_events_.wait_for(lock, wait, [&] {
      return job->seq > seq || finished(job->row.status) || stop_streams_ || !jobs_.count(id);
    });
    for (const auto& [s, ev] : job->recent)
      if (s > seq) out.push_back(ev);
    seq = job->seq;
  }
  if (!jobs_.count(id)) {
    out.push_back({"deleted", "", {{"id", id}}});
    return false;
  }
  if (finished(job->row.status)) {
    out.push_back({"done", std::to_string(seq), status_json(*job)});
    return false;
  }
  if (stop_streams_) {
    out.push_back({"shutdown", "", {{"detail", "the server is shutting down; reconnect later"}}});
    return false;
  }
  return true;
}

void JobService::worker_loop() {
  lower_thread_priority();
  for (;;) {
    std::shared_ptr<Job> job;
    {
      std::unique_lock lock(mu_);
      cv_work_.wait(lock, [&] { return stop_workers_ || !queue_.empty(); });
      if (stop_workers_) return;  // what is still queued stays queued in the store
      auto id = queue_.front();
      queue_.pop_front();
      auto it = jobs_.find(id);
      if (it == jobs_.end() || it->second->row.status != "queued") continue;
      job = it->second;
      job->row.status = "running";
      job->row.started_ms = now_ms();
      job->row.attempts += 1;
      ++running_;
      push_event(*job, "status", status_json(*job));
    }
    cv_events_.notify_all();
    spdlog::info("job {} running (attempt {})", job->row.id, job->row.attempts);
    try {
      store_.mark_running(job->row.id, job->row.started_ms);
    } catch (const std::exception& e) {
      spdlog::error("job {}: cannot record start: {}", job->row.id, e.what());
    }
    run(job);
  }
}

void JobService::run(const std::shared_ptr<Job>& job) {
  SolveHooks hooks;
  hooks.on_iteration = [&](const IterationRecord& rec) {
    {
      std::lock_guard lock(mu_);
      job->has_progress = true;
      job->last = rec;
      push_event(*job, "iteration", codec::to_json(rec));
    }
    cv_events_.notify_all();
  };
  hooks.on_restart = [&](const Restart& restart) {
    {
      std::lock_guard lock(mu_);
      job->has_progress = false;
      ++job->restarts;
      push_event(*job, "restart", codec::to_json(restart));
    }
    cv_events_.notify_all();
  };
  hooks.cancel_requested = [&] { return job->cancel.load() || job->preempt.load(); };

  auto t0 = std::chrono::steady_clock::now();
  std::string outcome, result_text;
  json summary, error;
  try {
    SolveResult res = solve(job->spec, hooks);
    if (!res.has_solution()) throw std::runtime_error("numerical breakdown: " + res.breakdown);
    result_text = dump(codec::to_json(res));
    summary = {{"J", res.J},
               {"theta", res.theta},
               {"solver_status", name(res.status)},
               {"iterations_done", res.iterations_done()},
               {"iterations", job->spec.solver.iterations},
               {"solve_ms", res.stats.solve_ms}};
    if (!res.warnings.empty()) summary["warnings"] = res.warnings;
    if (res.status == SolveStatus::cancelled)
      outcome = job->cancel ? "cancelled" : "requeue";
    else
      outcome = "succeeded";
  } catch (const InvalidSpec& e) {
    outcome = "failed";
    error = {
        {"type", "invalid-spec"}, {"detail", e.what()}, {"errors", codec::to_json(e.errors())}};
  } catch (const std::exception& e) {
    outcome = "failed";
    error = {{"type", "solver-error"}, {"detail", e.what()}};
  }
  double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // The store first, then memory: a client that sees the new status can
  // fetch the result.
  JobRow row;
  {
    std::lock_guard lock(mu_);
    row = job->row;
  }
  if (outcome == "requeue") {
    row.status = "queued";
    row.started_ms = 0;
  } else {
    row.status = outcome;
    row.finished_ms = now_ms();
    row.summary = summary.is_null() ? "" : dump(summary);
    row.error = error.is_null() ? "" : dump(error);
  }
  try {
    if (outcome == "requeue")
      store_.requeue(row.id);
    else
      store_.finish(row, result_text);
  } catch (const std::exception& e) {
    spdlog::error("job {}: cannot store its end: {}", row.id, e.what());
  }
  if (outcome != "requeue") metrics_.finished(outcome, seconds);
  {
    std::lock_guard lock(mu_);
    job->row = row;
    if (outcome == "requeue") {
      job->has_progress = false;
    } else {
      job->summary = summary;
      job->error = error;
    }
    --running_;
    prune_requested_ = true;
  }
  cv_events_.notify_all();
  cv_idle_.notify_all();
  cv_janitor_.notify_all();
  if (outcome == "requeue") {
    spdlog::info("job {} interrupted by shutdown after {:.3f} s; left queued", row.id, seconds);
    return;
  }
  if (outcome == "failed")
    spdlog::warn("job {} failed after {:.3f} s: {}", row.id, seconds, error.value("detail", ""));
  else
    spdlog::info("job {} {} in {:.3f} s (J = {})", row.id, outcome, seconds,
                 summary.value("J", 0.0));
}

void JobService::janitor_loop() {
  std::unique_lock lock(mu_);
  while (!stop_janitor_) {
    // Age-based pruning needs the periodic wake-up; count-based the nudge.
    cv_janitor_.wait_for(lock, std::chrono::seconds(5),
                         [&] { return stop_janitor_ || prune_requested_; });
    if (stop_janitor_) break;
    prune_requested_ = false;
    lock.unlock();
    prune();
    lock.lock();
  }
}

void JobService::prune() {
  if (options_.retention_count <= 0 && options_.retention_age_s <= 0) return;
  std::vector<std::string> doomed;
  {
    std::lock_guard lock(mu_);
    auto cutoff = now_ms() - static_cast<std::int64_t>(options_.retention_age_s * 1000);
    long kept = 0;
    for (auto it = jobs_.rbegin(); it != jobs_.rend(); ++it) {  // newest first
      const auto& r = it->second->row;
      if (!finished(r.status)) continue;
      bool too_many = options_.retention_count > 0 && kept >= options_.retention_count;
      bool too_old = options_.retention_age_s > 0 && r.finished_ms < cutoff;
      if (too_many || too_old)
        doomed.push_back(r.id);
      else
        ++kept;
    }
    for (const auto& id : doomed) {
      auto it = jobs_.find(id);
      if (!it->second->row.idempotency_key.empty()) idem_.erase(it->second->row.idempotency_key);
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
  if (stop_janitor_) return;  // already done
  accepting_ = false;
  stop_streams_ = true;
  stop_workers_ = true;  // take no new jobs; queued ones stay queued in the store
  cv_work_.notify_all();
  cv_events_.notify_all();
  if (running_ > 0) {
    spdlog::info("shutdown: waiting up to {:.1f} s for {} running job(s)",
                 double(grace.count()) / 1000, running_);
    if (!cv_idle_.wait_for(lock, grace, [&] { return running_ == 0; })) {
      spdlog::warn("shutdown: grace period over; interrupting {} job(s), they stay queued",
                   running_);
      for (auto& [id, job] : jobs_)
        if (job->row.status == "running") job->preempt = true;
    }
  }
  stop_janitor_ = true;
  cv_janitor_.notify_all();
  lock.unlock();
  for (auto& t : workers_) t.join();  // a preempted solve stops within one iteration
  workers_.clear();
  if (janitor_.joinable()) janitor_.join();
  std::size_t queued = 0;
  {
    std::lock_guard relock(mu_);
    for (const auto& [id, job] : jobs_) queued += job->row.status == "queued";
  }
  spdlog::info("shutdown: {} job(s) left queued for the next start", queued);
}

std::size_t JobService::queue_depth() const {
  std::lock_guard lock(mu_);
  return queue_.size();
}

std::size_t JobService::running() const {
  std::lock_guard lock(mu_);
  return running_;
}

}  // namespace otoc::server
