// The job service's admission, reads, cancel and delete.
#include "jobs.hpp"

#include <malloc.h>

#include <spdlog/spdlog.h>

#include "admission.hpp"
#include "errors.hpp"
#include "ids.hpp"
#include "job_entry.hpp"
#include "otoc/codec/codec.hpp"

namespace otoc::server {

using nlohmann::json;

namespace {

// K of a job without a summary, for its progress: read from the stored spec
// without parsing all of it into a ProblemSpec.
int iterations_in(const std::string& spec_text) {
  json spec = json::parse(spec_text, nullptr, false);
  const json::json_pointer k("/solver/iterations");
  return spec.contains(k) && spec[k].is_number_integer() ? spec[k].get<int>() : 0;
}

}  // namespace

JobService::JobService(Engine& engine, Metrics& metrics, JobServiceOptions options)
    : engine_(engine), metrics_(metrics), options_(options) {
  engine_.subscribe(this);
}

JobService::~JobService() {
  {
    std::lock_guard lock(outbox_mu_);
    stop_publish_ = true;
  }
  cv_outbox_.notify_all();
  if (publisher_.joinable()) publisher_.join();
}

Submission JobService::submit(const json& request, const ProblemSpec& spec,
                              const std::string& key) {
  admit_check(over_budget(spec, options_.budget), accepting());
  JobRecord r;
  r.id = new_job_id();
  r.problem = spec.problem;
  r.request = dump(request);  // object keys are sorted: equal bodies, equal text
  r.spec = dump(codec::to_json(spec));
  r.idempotency_key = key;
  r.created_ms = now_ms();
  r.work = estimated_work(spec);
  auto in = engine_.insert_job(r);  // durable (and workers woken) before anyone hears of the id
  if (in.full) metrics_.rejected_full();
  const QueueBound bound{"job", engine_.node().queue_size, "--queue-size", 2};
  if (const auto earlier = admitted(std::move(in), r, "job", bound, 1)) {
    JobPtr here;
    const EngineJob now = find(earlier->id, here);
    std::lock_guard lock(mu_);
    return {here ? here->view() : view_of(now), now.record.id, true};
  }
  metrics_.submitted();
  spdlog::info("job {} queued ({})", r.id, name(r.problem));
  // Its K from the spec at hand, not parsed again from the stored text.
  return {status_json(r, {spec.solver.iterations, 0, std::nullopt}, false), r.id, false};
}

json JobService::view_of(const EngineJob& j, Progress live) {
  live.iterations = j.record.summary ? j.record.summary->iterations : iterations_in(j.record.spec);
  return status_json(j.record, live, j.cancel_requested);
}

EngineJob JobService::find(const std::string& id, JobPtr& here) const {
  {
    std::lock_guard lock(mu_);
    if (auto it = jobs_.find(id); it != jobs_.end() && it->second->here) {
      here = it->second;
      return {here->record, here->cancel, engine_.node().node_id};
    }
  }
  auto j = engine_.job(id);
  if (!j) throw not_found("no job with id '" + id + "'");
  return std::move(*j);
}

json JobService::status(const std::string& id) const {
  JobPtr here;
  const EngineJob j = find(id, here);
  if (!here) return view_of(j);
  std::lock_guard lock(mu_);
  return here->view();
}

std::string JobService::status_text(const std::string& id, bool& finished) const {
  {
    std::lock_guard lock(mu_);
    if (auto it = jobs_.find(id); it != jobs_.end() && it->second->here) {
      finished = is_finished(it->second->record.status);
      return it->second->view_text();
    }
  }
  auto j = engine_.job(id);
  if (!j) throw not_found("no job with id '" + id + "'");
  finished = is_finished(j->record.status);
  return dump(view_of(*j));
}

json JobService::list(const std::set<JobStatus>& statuses, std::size_t limit,
                      const std::string& cursor, bool with_spec) const {
  auto rows = engine_.jobs(statuses, limit + 1, cursor);
  json items = json::array();
  json next = nullptr;
  std::lock_guard lock(mu_);
  for (const auto& row : rows) {
    if (items.size() == limit) {
      next = items.back()["id"];
      break;
    }
    auto it = jobs_.find(row.record.id);
    items.push_back(it != jobs_.end() && it->second->here ? it->second->view() : view_of(row));
    if (with_spec) items.back()["spec"] = json::parse(row.record.spec, nullptr, false);
  }
  return {{"jobs", std::move(items)}, {"next_cursor", std::move(next)}};
}

namespace {

void require_finished(const JobRecord& r) {
  if (!is_finished(r.status)) {
    auto e = conflict("job " + r.id + " is " + name(r.status) + "; its result is not ready");
    e.extra["job_status"] = name(r.status);
    e.headers.emplace_back("Retry-After", "1");
    throw e;
  }
}

// A recomputed result frees its arrays when its last reader is done, and
// hands the pages back to the system: a large one is tens of MB.
void release(const SolveResult* r) {
  const bool large = r->u.size() > 100'000;
  delete r;
  if (large) ::malloc_trim(0);
}

}  // namespace

std::optional<json> JobService::result_head(const std::string& id) const {
  JobPtr here;
  const JobRecord r = find(id, here).record;
  require_finished(r);
  if (!r.summary) return std::nullopt;
  return json{{"J", r.summary->solve.J},
              {"theta", r.summary->solve.theta},
              {"status", name(r.summary->solve.solver_status)}};
}

JobResult JobService::result(const std::string& id) const {
  JobPtr here;
  const JobRecord r = find(id, here).record;
  require_finished(r);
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
    return JobResult{"", std::shared_ptr<const SolveResult>(std::move(h), p),
                     slot->gradient_norm_known};
  };
  std::lock_guard build(slot->mu);  // one recomputation; the others wait for it
  if (auto shared = slot->value.lock()) return handle(std::move(shared));
  auto stored = engine_.result(id);
  if (!stored) throw not_found("job " + id + " ended without a result (see its error)");
  if (!stored->legacy.empty()) return {std::move(stored->legacy), nullptr};
  Expanded expanded = expand(codec::parse_problem(json::parse(r.spec)), *stored);
  std::shared_ptr<const SolveResult> solution(new SolveResult(std::move(expanded.result)), release);
  slot->value = solution;
  slot->gradient_norm_known = expanded.gradient_norm_known;
  return handle(std::move(solution));
}

std::string JobService::spec(const std::string& id) const {
  JobPtr here;
  return find(id, here).record.spec;
}

std::pair<Removal, json> JobService::cancel_or_delete(const std::string& id) {
  EngineJob after;
  const Removal what = engine_.cancel_or_delete(id, after);
  json view;
  {
    std::lock_guard lock(mu_);
    auto it = jobs_.find(id);
    JobPtr entry = it == jobs_.end() ? nullptr : it->second;
    if (what == Removal::deleted && entry) jobs_.erase(it);  // its streams end: deleted
    if (what == Removal::cancelled && entry && !entry->here) entry->record = after.record;
    if (what == Removal::cancelling && entry && entry->here) {
      entry->cancel = true;  // ours: the solver polls this before every iteration
      view = entry->view();
    } else if (what == Removal::cancelling && after.owner == engine_.node().node_id) {
      cancel_asked_.insert(id);  // claimed here, its run not yet set up: take() flags it
    }
  }
  cv_events_.notify_all();
  switch (what) {
    case Removal::missing: throw not_found("no job with id '" + id + "'");
    case Removal::cancelled:
      metrics_.finished(JobStatus::cancelled, 0);
      spdlog::info("job {} cancelled while queued", id);
      return {what, view_of(after)};
    case Removal::cancelling:
      spdlog::info("job {} cancel requested while running", id);
      return {what, view.is_null() ? view_of(after) : std::move(view)};
    case Removal::deleted: break;
  }
  spdlog::info("job {} deleted", id);
  return {what, nullptr};
}

std::size_t JobService::queue_depth() const {
  try {
    return engine_.queued();  // every node's alike on a shared database
  } catch (const std::exception&) {
    return 0;  // the database is unreachable (health says so)
  }
}

std::size_t JobService::running() const {
  std::lock_guard lock(mu_);
  return running_;
}

bool JobService::accepting() const {
  std::lock_guard lock(mu_);
  return accepting_;
}

void JobService::stopping() {
  {
    std::lock_guard lock(mu_);
    accepting_ = false;
    stop_streams_ = true;
  }
  cv_events_.notify_all();
}

}  // namespace otoc::server
