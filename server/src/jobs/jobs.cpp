// The job service's admission, reads, cancel and delete.
#include "jobs.hpp"

#include <malloc.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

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
  // Its real numbers left out as they are read: a guess's million values
  // would take tens of MB to hold here, for one integer.
  json spec = json::parse(
      spec_text,
      [](int, json::parse_event_t e, json& v) {
        return !(e == json::parse_event_t::value && v.is_number_float());
      },
      false);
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

json JobService::listed(const EngineJob& row) const {
  auto it = jobs_.find(row.record.id);
  return it != jobs_.end() && it->second->here ? it->second->view() : view_of(row);
}

namespace {

// A sorted page's cursor: the last job's id and key ("<id>" alone when it
// has none), so that the next page starts after it even if it was deleted.
std::string sorted_cursor(const Ranked& o) {
  if (!o.key) return o.id;
  char key[32];
  std::snprintf(key, sizeof key, "%.17g", *o.key);
  return o.id + "~" + key;
}
Ranked cursor_position(const std::string& cursor) {
  Ranked o;
  const auto tilde = cursor.find('~');
  o.id = cursor.substr(0, tilde);
  if (tilde != std::string::npos) {
    const std::string key = cursor.substr(tilde + 1);
    char* end = nullptr;
    const double v = std::strtod(key.c_str(), &end);
    if (key.empty() || *end || !std::isfinite(v))
      throw bad_request("cursor must be the next_cursor of an earlier page");
    o.key = v;
  }
  if (!looks_like_job_id(o.id))
    throw bad_request("cursor must be the next_cursor of an earlier page");
  return o;
}

}  // namespace

// The engine's rows a page of kScan at a time, each reduced to its status
// body at once: a row holds the job's request and spec, up to a body's size
// each, which no listing keeps.
json JobService::list(const JobQuery& q, std::size_t limit, const std::string& cursor) const {
  constexpr std::size_t kScan = 8;
  json items = json::array();
  json next = nullptr;
  if (!q.searches()) {
    if (!cursor.empty() && !looks_like_job_id(cursor))
      throw bad_request("cursor must be the next_cursor of an earlier page");
    for (std::string from = cursor;;) {
      auto rows = engine_.jobs(q.statuses, kScan, from);
      std::lock_guard lock(mu_);
      for (const auto& row : rows) {
        if (items.size() == limit) {
          next = items.back()["id"];
          return {{"jobs", std::move(items)}, {"next_cursor", std::move(next)}};
        }
        items.push_back(listed(row));
      }
      if (rows.size() < kScan) break;
      from = rows.back().record.id;
    }
    return {{"jobs", std::move(items)}, {"next_cursor", std::move(next)}};
  }
  // Every stored job is looked at, newest first: a search in the default
  // order stops once the page is full, a sorted one reads them all and
  // keeps a page's worth of keys and ids.
  std::optional<Ranked> after;
  std::string from = cursor;
  if (q.sort && !cursor.empty()) {
    after = cursor_position(cursor);
    from.clear();
  } else if (!cursor.empty() && !looks_like_job_id(cursor)) {
    throw bad_request("cursor must be the next_cursor of an earlier page");
  }
  SortedPage sorted(q.ascending, limit, after);
  for (;;) {
    auto rows = engine_.jobs(q.statuses, kScan, from);
    for (auto& row : rows) {
      const json facts = job_facts(row.record);
      if (!matches(q, row.record, facts)) continue;
      if (q.sort) {
        sorted.offer({sort_key(q, facts), row.record.id});
        continue;
      }
      if (items.size() == limit) {
        next = items.back()["id"];
        return {{"jobs", std::move(items)}, {"next_cursor", std::move(next)}};
      }
      std::lock_guard lock(mu_);
      items.push_back(listed(row));
    }
    if (rows.size() < kScan) break;
    from = rows.back().record.id;
  }
  if (!q.sort) return {{"jobs", std::move(items)}, {"next_cursor", std::move(next)}};
  // The page's bodies, read now: a job deleted since it was ranked is left out.
  const std::vector<Ranked> page = sorted.take();
  for (std::size_t i = 0; i < page.size(); ++i) {
    if (i == limit) {
      next = sorted_cursor(page[i - 1]);
      break;
    }
    if (auto row = engine_.job(page[i].id)) {
      std::lock_guard lock(mu_);
      items.push_back(listed(*row));
    }
  }
  return {{"jobs", std::move(items)}, {"next_cursor", std::move(next)}};
}

namespace {

// A JSON merge patch (RFC 7396) of a job's name, notes and tags: absent
// members stay, null clears one. Tags are each at most 64 characters, with
// no comma (GET /jobs?tag=a,b lists them), 32 at most; a name at most 200
// characters, notes at most 10,000.
[[noreturn]] void refuse(const std::vector<FieldError>& errors) {
  const auto& first = errors[0];
  auto e = unprocessable((first.pointer.empty() ? "the patch" : first.pointer) + " " +
                         first.message + (errors.size() > 1 ? " (and more: see errors)" : ""));
  e.extra["errors"] = codec::to_json(errors);
  throw e;
}

JobAnnotation patched(JobAnnotation a, const json& patch) {
  std::vector<FieldError> errors;
  if (!patch.is_object()) errors.push_back({"", "must be an object with name, notes or tags"});
  auto text = [&](const char* key, std::string& into, std::size_t at_most) {
    if (!patch.contains(key)) return;
    const json& v = patch[key];
    const std::string ptr = std::string("/") + key;
    if (v.is_null()) return into.clear();
    if (!v.is_string()) return errors.push_back({ptr, "must be a string or null"});
    if (v.get<std::string>().size() > at_most)
      return errors.push_back({ptr, "must be at most " + std::to_string(at_most) + " bytes"});
    into = v.get<std::string>();
  };
  if (!patch.is_object()) refuse(errors);
  for (const auto& [key, v] : patch.items())
    if (key != "name" && key != "notes" && key != "tags")
      errors.push_back({"/" + key, "is not a member of a job's annotation (name, notes, tags)"});
  text("name", a.name, 200);
  text("notes", a.notes, 10000);
  if (patch.contains("tags")) {
    const json& tags = patch["tags"];
    std::vector<std::string> out;
    if (!tags.is_null() && !tags.is_array())
      errors.push_back({"/tags", "must be an array or null"});
    if (tags.is_array() && tags.size() > 32)
      errors.push_back({"/tags", "must have at most 32 tags"});
    for (std::size_t i = 0; tags.is_array() && i < tags.size(); ++i) {
      const std::string ptr = "/tags/" + std::to_string(i);
      const json& t = tags[i];
      if (!t.is_string()) {
        errors.push_back({ptr, "must be a string"});
        continue;
      }
      const auto& s = t.get_ref<const std::string&>();
      if (s.empty() || s.size() > 64 || s.find(',') != std::string::npos)
        errors.push_back({ptr, "must be 1 to 64 bytes without a comma"});
      else if (std::find(out.begin(), out.end(), s) == out.end())
        out.push_back(s);
    }
    a.tags = std::move(out);
  }
  if (!errors.empty()) refuse(errors);
  return a;
}

}  // namespace

json JobService::annotate(const std::string& id, const json& patch) {
  JobPtr here;
  const EngineJob now = find(id, here);
  EngineJob after;
  if (!engine_.annotate(id, patched(now.record.annotation, patch), after))
    throw not_found("no job with id '" + id + "'");
  std::lock_guard lock(mu_);
  if (auto it = jobs_.find(id); it != jobs_.end()) {
    it->second->record.annotation = after.record.annotation;
    if (it->second->here) return it->second->view();
  }
  return view_of(after);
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
