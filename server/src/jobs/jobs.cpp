// The job service's registry: loading, admission, reads, cancel and delete,
// and event streams. Workers, retention and shutdown are in job_workers.cpp.
#include "jobs.hpp"

#include <malloc.h>

#include <cstdio>

#include <spdlog/spdlog.h>

#include "errors.hpp"
#include "ids.hpp"
#include "job_entry.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/validate.hpp"

namespace otoc::server {

using nlohmann::json;

namespace {

// K of a finished job without a summary, for its progress: read from the
// stored spec without parsing all of it into a ProblemSpec.
int iterations_in(const std::string& spec_text) {
  json spec = json::parse(spec_text, nullptr, false);
  const json::json_pointer k("/solver/iterations");
  return spec.contains(k) && spec[k].is_number_integer() ? spec[k].get<int>() : 0;
}

// A submission's record as it is first stored, on either queue.
JobRecord queued_record(const ProblemSpec& spec, const std::string& canonical,
                        const std::string& key) {
  JobRecord r;
  r.id = new_job_id();
  r.status = JobStatus::queued;
  r.problem = spec.problem;
  r.request = canonical;
  r.spec = dump(codec::to_json(spec));
  r.idempotency_key = key;
  r.created_ms = now_ms();
  r.work = estimated_work(spec);
  return r;
}

}  // namespace

JobService::JobService(Store& store, Metrics& metrics, JobServiceOptions options)
    : store_(store), metrics_(metrics), options_(options) {}

JobService::~JobService() { shutdown(std::chrono::milliseconds(0)); }

void JobService::start() {
  if (cluster_) return cluster_start();
  std::vector<std::string> restarted;
  {
    std::lock_guard lock(mu_);
    for (auto& record : store_.load_all()) {
      auto job = std::make_shared<Job>();
      job->record = std::move(record);
      JobRecord& r = job->record;
      if (r.summary) {
        job->live.iterations = r.summary->iterations;
      } else if (is_finished(r.status)) {
        job->live.iterations = iterations_in(r.spec);
      } else {
        try {
          job->spec = codec::parse_problem(json::parse(r.spec));
          job->live.iterations = job->spec->solver.iterations;
          job->work = estimated_work(*job->spec);
        } catch (const std::exception& e) {
          // Cannot happen with specs this version accepted; say so rather than loop.
          r.status = JobStatus::failed;
          r.finished_ms = now_ms();
          r.error = JobError{JobErrorType::invalid_stored_spec, e.what(), {}};
          store_.finish(r, {});
        }
      }
      if (r.status == JobStatus::running) restarted.push_back(r.id);
      if (r.status == JobStatus::running || r.status == JobStatus::queued) {
        r.status = JobStatus::queued;
        r.started_ms = 0;
        queue_.push_back(r.id);
      }
      if (!r.idempotency_key.empty()) keys_.restore(r.idempotency_key, r.id, r.request);
      jobs_[r.id] = job;
    }
    accepting_ = true;
  }
  for (const auto& id : restarted) {
    store_.requeue(id);
    spdlog::info("job {} re-queued: it was running when the server stopped", id);
  }
  if (!queue_.empty()) spdlog::info("{} job(s) queued from the store", queue_.size());
  for (int i = 0; i < options_.workers; ++i)
    workers_.emplace_back([this] { worker_loop(/*express=*/false); });
  if (options_.express_work > 0) workers_.emplace_back([this] { worker_loop(/*express=*/true); });
  janitor_.start();
}

JobService::JobPtr JobService::find(const std::string& id) const {
  auto it = jobs_.find(id);
  if (it == jobs_.end()) throw not_found("no job with id '" + id + "'");
  return it->second;
}

Submission JobService::submit(const json& request, const ProblemSpec& spec,
                              const std::string& key) {
  if (auto over = work_limit_errors(spec, options_.max_work); !over.empty())
    throw InvalidSpec(std::move(over));
  std::string canonical = dump(request);  // object keys are sorted: equal bodies, equal text
  if (cluster_) {
    {
      std::lock_guard lock(mu_);
      if (!accepting_) throw unavailable("shutting-down", "the server is shutting down", 5);
    }
    return cluster_submit(queued_record(spec, canonical, key), spec);
  }
  {
    std::lock_guard lock(mu_);
    if (!accepting_) throw unavailable("shutting-down", "the server is shutting down", 5);
  }
  auto job = std::make_shared<Job>();
  job->spec = spec;
  job->work = estimated_work(spec);
  job->live.iterations = spec.solver.iterations;
  job->record = queued_record(spec, canonical, key);
  auto& r = job->record;
  if (!key.empty())
    if (auto first = keys_.admit(key, canonical, r.id)) {
      std::lock_guard lock(mu_);
      return {find(*first)->view(), *first, true};
    }
  std::unique_lock lock(mu_);
  if (queue_.size() + reserved_ >= static_cast<std::size_t>(options_.queue_size)) {
    lock.unlock();
    if (!key.empty()) keys_.failed(key);
    refuse_full();
  }
  ++reserved_;
  lock.unlock();

  try {
    store_.insert(r);  // durable before anyone hears of the id
  } catch (...) {
    lock.lock();
    --reserved_;
    lock.unlock();
    if (!key.empty()) keys_.failed(key);
    throw;
  }

  lock.lock();
  --reserved_;
  jobs_[r.id] = job;
  queue_.push_back(r.id);
  Submission out{job->view(), r.id, false};
  lock.unlock();
  if (!key.empty()) keys_.committed(key);
  cv_work_.notify_all();  // the express worker waits on it too, for short jobs only
  cv_events_.notify_all();
  metrics_.submitted();
  spdlog::info("job {} queued ({})", r.id, name(r.problem));
  return out;
}

void JobService::refuse_full() {
  metrics_.rejected_full();
  throw unavailable(
      "queue-full",
      "the job queue is full (" + std::to_string(options_.queue_size) + " waiting); retry later",
      2);
}

json JobService::status(const std::string& id) const {
  if (cluster_) {
    JobPtr local;
    auto j = cluster_find(id, local);
    if (j) return cluster_view(*j);
    std::lock_guard lock(mu_);
    return local->view();
  }
  std::lock_guard lock(mu_);
  return find(id)->view();
}

std::string JobService::status_text(const std::string& id, bool& finished) const {
  if (cluster_) {
    JobPtr local;
    if (auto j = cluster_find(id, local)) {
      finished = is_finished(j->record.status);
      return dump(cluster_view(*j));
    }
    std::lock_guard lock(mu_);
    finished = is_finished(local->record.status);
    return local->view_text();
  }
  std::lock_guard lock(mu_);
  JobPtr job = find(id);
  finished = is_finished(job->record.status);
  return job->view_text();
}

json JobService::list(const std::set<JobStatus>& statuses, std::size_t limit,
                      const std::string& cursor, bool with_spec) const {
  if (cluster_) return cluster_list(statuses, limit, cursor, with_spec);
  std::lock_guard lock(mu_);
  json items = json::array();
  json next = nullptr;
  // Newest first: walk the id-ordered map backwards from just below the cursor.
  auto it = cursor.empty() ? jobs_.end() : jobs_.lower_bound(cursor);
  while (it != jobs_.begin()) {
    --it;
    const Job& job = *it->second;
    if (!statuses.empty() && !statuses.count(job.record.status)) continue;
    if (items.size() == limit) {
      next = items.back()["id"];
      break;
    }
    items.push_back(job.view());
    if (with_spec) items.back()["spec"] = json::parse(job.record.spec, nullptr, false);
  }
  return {{"jobs", std::move(items)}, {"next_cursor", std::move(next)}};
}

void JobService::require_finished(const std::string& id) const {
  require_finished(id, find(id)->record.status);
}

void JobService::require_finished(const std::string& id, JobStatus status) const {
  if (!is_finished(status)) {
    auto e = conflict("job " + id + " is " + name(status) + "; its result is not ready");
    e.extra["job_status"] = name(status);
    e.headers.emplace_back("Retry-After", "1");
    throw e;
  }
}

JobRecord JobService::record_of(const std::string& id) const {
  if (cluster_) {
    JobPtr local;
    if (auto j = cluster_find(id, local)) return std::move(j->record);
    std::lock_guard lock(mu_);
    return local->record;
  }
  std::lock_guard lock(mu_);
  return find(id)->record;
}

std::optional<json> JobService::result_head(const std::string& id) const {
  if (cluster_) {
    const JobRecord r = record_of(id);
    require_finished(id, r.status);
    if (!r.summary) return std::nullopt;
    return json{{"J", r.summary->solve.J},
                {"theta", r.summary->solve.theta},
                {"status", name(r.summary->solve.solver_status)}};
  }
  std::lock_guard lock(mu_);
  require_finished(id);
  const auto& summary = find(id)->record.summary;
  if (!summary) return std::nullopt;
  return json{{"J", summary->solve.J},
              {"theta", summary->solve.theta},
              {"status", name(summary->solve.solver_status)}};
}

namespace {
// A recomputed result frees its arrays when its last reader is done, and
// hands the pages back to the system: a large one is tens of MB.
void release(const SolveResult* r) {
  const bool large = r->u.size() > 100'000;
  delete r;
  if (large) ::malloc_trim(0);
}
}  // namespace

JobResult JobService::result(const std::string& id) const {
  std::string spec_text;
  if (cluster_) {
    JobRecord r = record_of(id);
    require_finished(id, r.status);
    spec_text = std::move(r.spec);
  } else {
    std::lock_guard lock(mu_);
    require_finished(id);
    spec_text = find(id)->record.spec;
  }
  std::shared_ptr<Expansion> slot;
  {
    std::lock_guard lock(expansions_mu_);
    std::erase_if(expansions_, [](const auto& kv) { return kv.second.expired(); });
    auto& weak = expansions_[id];
    slot = weak.lock();
    if (!slot) weak = slot = std::make_shared<Expansion>();
  }
  // Each reader's handle keeps the slot alive with the result, so a reader
  // arriving meanwhile finds both.
  struct Handle {
    std::shared_ptr<Expansion> slot;
    std::shared_ptr<const SolveResult> value;
  };
  auto handle = [&](std::shared_ptr<const SolveResult> value) {
    auto h = std::make_shared<Handle>(Handle{slot, std::move(value)});
    const SolveResult* p = h->value.get();
    return JobResult{"", std::shared_ptr<const SolveResult>(std::move(h), p)};
  };
  std::lock_guard build(slot->mu);  // one recomputation; the others wait for it
  if (auto shared = slot->value.lock()) return handle(std::move(shared));
  auto stored = store_.result(id);
  if (!stored) throw not_found("job " + id + " ended without a result (see its error)");
  if (!stored->legacy.empty()) return {std::move(stored->legacy), nullptr};
  std::shared_ptr<const SolveResult> solution(
      new SolveResult(expand(codec::parse_problem(json::parse(spec_text)), *stored)), release);
  slot->value = solution;
  return handle(std::move(solution));
}

std::string JobService::spec(const std::string& id) const {
  if (cluster_) return record_of(id).spec;
  std::lock_guard lock(mu_);
  return find(id)->record.spec;
}

std::pair<Removal, json> JobService::cancel_or_delete(const std::string& id) {
  if (cluster_) return cluster_cancel_or_delete(id);
  std::unique_lock lock(mu_);
  JobPtr job = find(id);
  auto& r = job->record;
  if (r.status == JobStatus::queued) {
    r.status = JobStatus::cancelled;
    r.finished_ms = now_ms();
    job->spec.reset();
    std::erase(queue_, id);
    json st = job->view();
    JobRecord row = r;
    lock.unlock();
    store_.finish(row, {});
    metrics_.finished(JobStatus::cancelled, 0);
    cv_events_.notify_all();
    spdlog::info("job {} cancelled while queued", id);
    return {Removal::cancelled, st};
  }
  if (r.status == JobStatus::running) {
    job->cancel = true;  // the solver polls this before every iteration
    spdlog::info("job {} cancel requested while running", id);
    return {Removal::cancelling, job->view()};
  }
  jobs_.erase(id);
  if (!r.idempotency_key.empty()) keys_.forget(r.idempotency_key);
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
    if (cluster_) {  // another node's job (or none): the shadow and the database
      lock.unlock();
      return watched_events(id, seq, first, wait, out);
    }
    if (first) throw not_found("no job with id '" + id + "'");
    out.push_back({EventKind::deleted, std::nullopt, {{"id", id}}});
    return false;
  }
  JobPtr job = it->second;
  auto gone = [&] { return !jobs_.count(id); };
  if (first) {
    seq = job->events.last_seq();
    out.push_back({EventKind::status, seq, job->view()});
  } else {
    cv_events_.wait_for(lock, wait, [&] {
      return job->events.last_seq() > seq || is_finished(job->record.status) || stop_streams_ ||
             gone();
    });
    // A stream too far behind gets the current state in place of what it missed.
    if (!job->events.since(seq, out))
      out.push_back({EventKind::status, job->events.last_seq(), job->view()});
    seq = job->events.last_seq();
  }
  // Alone, a job leaves jobs_ when it is deleted; in a cluster also when its
  // run here ends or is lost, and then the database says what became of it.
  if (gone() && !cluster_) {
    out.push_back({EventKind::deleted, std::nullopt, {{"id", id}}});
    return false;
  }
  if (is_finished(job->record.status)) {
    // Its own id, one past the last event's, so that a client that saw it
    // and reconnects is told to stop (204) and one that did not gets it.
    out.push_back({EventKind::done, seq + 1, job->view()});
    return false;
  }
  if (stop_streams_) {
    out.push_back({EventKind::shutdown,
                   std::nullopt,
                   {{"detail", "the server is shutting down; reconnect later"}}});
    return false;
  }
  if (gone()) {  // no longer this node's
    lock.unlock();
    return watched_events(id, seq, false, wait, out);
  }
  return true;
}

bool JobService::open_events(const std::string& id, std::optional<std::uint64_t> last_event_id,
                             std::uint64_t& seq, std::vector<StreamEvent>& out) {
  if (cluster_) {
    std::unique_lock lock(mu_);
    if (!jobs_.count(id)) {  // another node's job (or none): what the database says
      lock.unlock();
      return next_events(id, seq, true, std::chrono::milliseconds(0), out);
    }
  }
  {
    std::lock_guard lock(mu_);
    JobPtr job = find(id);
    const EventRing& ring = job->events;
    const JobStatus status = job->record.status;
    bool replayed = false;
    if (!stop_streams_) {
      // A reconnect gets what it missed, also after the job ended, while the
      // ring holds it.
      if (last_event_id)
        replayed = *last_event_id <= ring.last_seq() && ring.since(*last_event_id, out);
      else if (status == JobStatus::running)
        replayed = ring.from_start(out);
    }
    if (!replayed) {
      out.clear();
      out.push_back({EventKind::status, ring.last_seq(), job->view()});
    }
    seq = ring.last_seq();
  }
  // What comes now (done, deleted, shutdown) without waiting.
  return next_events(id, seq, false, std::chrono::milliseconds(0), out);
}

std::size_t JobService::queue_depth() const {
  if (cluster_) {
    try {
      return cluster_->queued();  // the cluster's queue: every node's alike
    } catch (const std::exception&) {
      return 0;  // the database is unreachable (health says so)
    }
  }
  std::lock_guard lock(mu_);
  return queue_.size();
}

std::size_t JobService::running() const {
  std::lock_guard lock(mu_);
  return running_;
}

}  // namespace otoc::server
