#include "sweeps.hpp"

#include <spdlog/spdlog.h>

#include <cstdio>

#include "api_paths.hpp"
#include "errors.hpp"
#include "ids.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/solver.hpp"
#include "run_solve.hpp"

namespace otoc::server {

using nlohmann::json;
using nlohmann::ordered_json;

namespace {

enum class PointState : std::uint8_t { waiting, running, succeeded, failed, cancelled };

std::string sweep_path(const std::string& id) { return api_path("/sweeps/") + id; }

}  // namespace

struct SweepService::Entry {
  SweepRecord record;
  codec::Sweep sweep;             // immutable once built: read without the lock
  std::vector<std::string> rows;  // by index; empty until the point has finished
  std::vector<PointState> state;
  std::size_t next = 0;  // no waiting point before it
  std::size_t waiting = 0, running = 0, succeeded = 0, failed = 0, cancelled = 0;
  std::atomic<bool> cancel{false};  // read by its running points' solves
  // Rate since this server first ran one of its points, for the ETA.
  std::chrono::steady_clock::time_point since{};
  std::size_t done_since = 0;

  std::size_t total() const { return state.size(); }
  bool settled() const { return waiting == 0 && running == 0; }

  json view(bool detail) const {
    std::optional<double> rate;
    if (done_since > 0) {
      const double s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
      if (s > 0) rate = double(done_since) / s;
    }
    return view_of(record, sweep, {waiting, running, succeeded, failed, cancelled}, rate, detail);
  }
};

json SweepService::view_of(const SweepRecord& record, const codec::Sweep& sweep, const Counts& n,
                           std::optional<double> rate, bool detail) {
  const std::size_t done = n.succeeded + n.failed, total = record.points;
  json eta = nullptr;
  if (!is_finished(record.status) && rate && *rate > 0) eta = double(n.queued + n.running) / *rate;
  json axes = json::array();
  for (const auto& a : sweep.axes) {
    json axis = {{"path", a.path}, {"spacing", codec::name(a.spacing)}, {"count", a.values.size()}};
    if (detail) axis["values"] = a.values;
    axes.push_back(std::move(axis));
  }
  auto time = [](std::int64_t ms) { return ms ? json(iso8601(ms)) : json(nullptr); };
  const std::string self = sweep_path(record.id);
  json out = {
      {"id", record.id},
      {"status", name(record.status)},
      {"created_at", time(record.created_ms)},
      {"started_at", time(record.started_ms)},
      {"finished_at", time(record.finished_ms)},
      {"mode", sweep.mode == codec::SweepMode::grid ? "grid" : "zip"},
      {"keep", sweep.keep == codec::SweepKeep::full ? "full" : "summary"},
      {"axes", std::move(axes)},
      {"points", total},
      {"counts",
       {{"queued", n.queued},
        {"running", n.running},
        {"succeeded", n.succeeded},
        {"failed", n.failed},
        {"cancelled", n.cancelled}}},
      {"progress",
       {{"done", done},
        {"total", total},
        {"fraction", total ? double(done) / double(total) : 1.0}}},
      {"points_per_second", rate ? json(*rate) : json(nullptr)},
      {"eta_seconds", eta},
      {"cancel_requested", record.status == JobStatus::cancelled},
      {"links", {{"self", self}, {"points", self + "/points"}, {"events", self + "/events"}}}};
  if (detail) out["document"] = codec::to_json(sweep);
  return out;
}

SweepService::SweepService(Store& store, Metrics& metrics, JobService& jobs,
                           RetentionPolicy retention, SweepLimits limits)
    : store_(store), metrics_(metrics), jobs_(jobs), limits_(limits), retention_(retention) {}

SweepService::~SweepService() {
  // Many nodes: the chunks this node still holds go back to the queue now,
  // not when their leases expire (the workers have stopped).
  std::vector<ChunkPtr> held;
  {
    std::lock_guard lock(mu_);
    held = chunks_;
  }
  for (const auto& k : held) write(k, ChunkEnd::release);
  janitor_.stop();
  std::unique_lock lock(mu_);
  cv_committed_.wait(lock, [&] { return committing_ == 0; });
}

void SweepService::request_prune() { janitor_.nudge(); }

void SweepService::prune() {
  if (!retention_.enabled()) return;
  std::vector<std::string> doomed;
  {
    std::lock_guard lock(mu_);
    std::vector<FinishedJob> finished;
    for (auto it = sweeps_.rbegin(); it != sweeps_.rend(); ++it)  // newest first
      if (is_finished(it->second->record.status) && it->second->settled())
        finished.push_back({it->first, it->second->record.finished_ms});
    doomed = jobs_to_prune(finished, retention_, now_ms());
    for (const auto& id : doomed) {
      auto it = sweeps_.find(id);
      if (!it->second->record.idempotency_key.empty())
        keys_.forget(it->second->record.idempotency_key);
      sweeps_.erase(it);
    }
  }
  for (const auto& id : doomed) {
    try {
      store_.remove_sweep(id);
    } catch (const std::exception& e) {
      spdlog::error("retention: cannot remove sweep {}: {}", id, e.what());
    }
  }
  if (!doomed.empty()) spdlog::info("retention: pruned {} finished sweep(s)", doomed.size());
}

void SweepService::start() {
  cluster_ = jobs_.cluster();
  if (cluster_) return;  // the database holds every sweep; its housekeeping prunes
  for (auto& rec : store_.load_sweeps()) {
    auto e = std::make_shared<Entry>();
    try {
      e->sweep = codec::parse_sweep(json::parse(rec.document));
    } catch (const std::exception& ex) {
      spdlog::error("sweep {}: its stored document cannot be read ({}); skipped", rec.id,
                    ex.what());
      continue;
    }
    e->record = rec;
    e->rows.resize(rec.points);
    const bool open = !is_finished(rec.status);
    e->state.assign(rec.points, open ? PointState::waiting : PointState::cancelled);
    for (auto& p : store_.load_points(rec.id)) {
      if (p.index >= rec.points) continue;
      e->state[p.index] =
          p.status == JobStatus::succeeded ? PointState::succeeded : PointState::failed;
      e->rows[p.index] = std::move(p.row);
    }
    for (auto s : e->state) {
      e->waiting += s == PointState::waiting;
      e->succeeded += s == PointState::succeeded;
      e->failed += s == PointState::failed;
      e->cancelled += s == PointState::cancelled;
    }
    e->cancel = rec.status == JobStatus::cancelled;
    waiting_ += e->waiting;
    if (open && e->waiting == 0) {  // its last point was stored, its end was not
      e->record.status = e->succeeded ? JobStatus::succeeded : JobStatus::failed;
      e->record.finished_ms = now_ms();
      persist(e->record);
    }
    if (open)
      spdlog::info("sweep {}: {} of {} point(s) still to run", rec.id, e->waiting, rec.points);
    if (!rec.idempotency_key.empty()) keys_.restore(rec.idempotency_key, rec.id, rec.request);
    sweeps_[rec.id] = std::move(e);
  }
  if (retention_.enabled()) {
    janitor_.nudge();  // what the policy drops from the last run
    janitor_.start();
  }
}

void SweepService::persist(const SweepRecord& r) {
  try {
    store_.update_sweep(r);
  } catch (const std::exception& e) {
    spdlog::error("sweep {}: cannot store its status: {}", r.id, e.what());
  }
}

SweepSubmission SweepService::submit(const json& request, codec::Sweep sweep,
                                     const std::string& key) {
  // One node runs its own sweeps: without workers it cannot take one.
  // Many nodes share every sweep's points.
  if (!cluster_ && jobs_.workers() == 0)
    throw unavailable("no-workers",
                      "this node runs no workers (--role api): submit sweeps to a node with "
                      "--role all or worker",
                      5);
  if (auto over = over_budget(sweep, limits_.budget); !over.empty())
    throw InvalidSpec(std::move(over));
  const std::string canonical = dump(request);
  if (cluster_) return cluster_submit(canonical, std::move(sweep), key);
  auto e = std::make_shared<Entry>();
  e->record.id = new_job_id();
  if (!key.empty())
    if (auto first = keys_.admit(key, canonical, e->record.id)) {
      std::lock_guard lock(mu_);
      return {find(*first)->view(true), *first, true};
    }
  e->record.request = canonical;
  e->record.document = dump(codec::to_json(sweep));
  e->record.idempotency_key = key;
  e->record.created_ms = now_ms();
  e->record.points = sweep.points();
  e->sweep = std::move(sweep);
  e->rows.resize(e->record.points);
  e->state.assign(e->record.points, PointState::waiting);
  e->waiting = e->record.points;
  {
    // The points waiting to run have a bound of their own, as queued jobs
    // do: the documented 100,000-point sweep fits, twenty of them do not.
    std::lock_guard lock(mu_);
    const std::size_t queued = waiting_ + reserved_points_;
    if (limits_.max_queued_points > 0 && queued + e->waiting > limits_.max_queued_points) {
      if (!key.empty()) keys_.failed(key);
      throw unavailable("queue-full",
                        std::to_string(queued) + " sweep point(s) are waiting to run; " +
                            std::to_string(e->waiting) + " more would pass this server's " +
                            "limit of " + std::to_string(limits_.max_queued_points) +
                            " (--max-queued-points): retry later",
                        30);
    }
    reserved_points_ += e->waiting;
  }
  try {
    store_.insert_sweep(e->record);
  } catch (...) {
    {
      std::lock_guard lock(mu_);
      reserved_points_ -= e->waiting;
    }
    if (!key.empty()) keys_.failed(key);
    throw;
  }
  json view;
  {
    std::lock_guard lock(mu_);
    waiting_ += e->waiting;
    reserved_points_ -= e->waiting;
    view = e->view(true);
    sweeps_[e->record.id] = e;
  }
  if (!key.empty()) keys_.committed(key);
  metrics_.sweep_submitted();
  spdlog::info("sweep {} queued: {} point(s)", e->record.id, e->record.points);
  jobs_.wake_workers();
  return {std::move(view), e->record.id, false};
}

SweepService::EntryPtr SweepService::find(const std::string& id) const {
  auto it = sweeps_.find(id);
  if (it == sweeps_.end()) throw not_found("no sweep with id '" + id + "'");
  return it->second;
}

json SweepService::status(const std::string& id, bool detail) const {
  if (cluster_) return cluster_view(cluster_find(id), detail);
  std::lock_guard lock(mu_);
  return find(id)->view(detail);
}

bool SweepService::finished(const std::string& id) const {
  if (cluster_) return cluster_find(id).record.finished_ms != 0;  // set once settled
  std::lock_guard lock(mu_);
  auto e = find(id);
  return is_finished(e->record.status) && e->settled();
}

void SweepService::wait_finished(const std::string& id, std::chrono::milliseconds timeout) const {
  std::unique_lock lock(mu_);
  if (cluster_) {  // woken by an end this node wrote; another node's is read after `timeout`
    cv_finished_.wait_for(lock, timeout);
    return;
  }
  cv_finished_.wait_for(lock, timeout, [&] {
    auto it = sweeps_.find(id);
    return it == sweeps_.end() || (is_finished(it->second->record.status) && it->second->settled());
  });
}

json SweepService::list(const std::set<JobStatus>& statuses, std::size_t limit,
                        const std::string& cursor) const {
  if (cluster_) return cluster_list(statuses, limit, cursor);
  std::lock_guard lock(mu_);
  json items = json::array();
  json next = nullptr;
  // Newest first: walk the id-ordered map backwards from just below the cursor.
  auto it = cursor.empty() ? sweeps_.end() : sweeps_.lower_bound(cursor);
  while (it != sweeps_.begin()) {
    --it;
    if (!statuses.empty() && !statuses.count(it->second->record.status)) continue;
    if (items.size() == limit) {
      next = items.back()["id"];
      break;
    }
    items.push_back(it->second->view(false));
  }
  return {{"sweeps", std::move(items)}, {"next_cursor", std::move(next)}};
}

SweepService::TableCopy SweepService::copy_table(const std::string& id,
                                                 const std::vector<std::string>& wanted) const {
  std::unique_lock lock(mu_, std::defer_lock);
  EntryPtr e;
  std::shared_ptr<const codec::Sweep> doc;
  if (cluster_) {
    doc = document(cluster_find(id).record);
  } else {
    lock.lock();
    e = find(id);
  }
  TableCopy t;
  t.columns = codec::point_columns(doc ? *doc : e->sweep);
  if (!wanted.empty()) {
    for (const auto& c : wanted)
      if (std::find(t.columns.begin(), t.columns.end(), c) == t.columns.end())
        throw bad_request("columns: '" + c + "' is not a column of this sweep's table");
    t.columns = wanted;
  }
  if (cluster_) {  // every node's points, in index order
    for (auto& p : store_.load_points(id)) t.rows.push_back(std::move(p.row));
    return t;
  }
  for (const auto& r : e->rows)
    if (!r.empty()) t.rows.push_back(r);
  return t;
}

ordered_json SweepService::table_json(const std::string& id,
                                      const std::vector<std::string>& wanted) const {
  const auto [columns, rows] = copy_table(id, wanted);
  ordered_json cols = ordered_json::object();
  for (const auto& c : columns) cols[c] = ordered_json::array();
  for (const auto& text : rows) {
    const auto row = ordered_json::parse(text);
    for (const auto& c : columns) cols[c].push_back(row.contains(c) ? row[c] : ordered_json());
  }
  return {{"columns", std::move(cols)}};
}

std::string SweepService::table_csv(const std::string& id,
                                    const std::vector<std::string>& wanted) const {
  const auto [columns, rows] = copy_table(id, wanted);
  std::string out = codec::csv_header(columns);
  for (const auto& text : rows) out += codec::csv_row(ordered_json::parse(text), columns);
  return out;
}

json SweepService::point(const std::string& id, std::size_t index) const {
  if (cluster_) return cluster_point(id, index);
  EntryPtr e;
  std::string row;
  PointState state;
  {
    std::lock_guard lock(mu_);
    e = find(id);
    if (index >= e->total())
      throw not_found("sweep " + id + " has no point " + std::to_string(index) + " (it has " +
                      std::to_string(e->total()) + ")");
    row = e->rows[index];
    state = e->state[index];
  }
  static constexpr const char* kStateNames[] = {"queued", "running", "succeeded", "failed",
                                                "cancelled"};
  const std::string self = sweep_path(id) + "/points/" + std::to_string(index);
  return {{"index", index},
          {"status", kStateNames[static_cast<int>(state)]},
          {"spec", e->sweep.point_spec(index)},
          {"summary", row.empty() ? json(nullptr) : json::parse(row)},
          {"links", {{"self", self}, {"result", self + "/result"}, {"sweep", sweep_path(id)}}}};
}

std::string SweepService::point_result(const std::string& id, std::size_t index) const {
  if (cluster_) return cluster_point_result(id, index);
  EntryPtr e;
  PointState state;
  {
    std::lock_guard lock(mu_);
    e = find(id);
    if (index >= e->total())
      throw not_found("sweep " + id + " has no point " + std::to_string(index));
    state = e->state[index];
  }
  if (state == PointState::failed)
    throw conflict("point " + std::to_string(index) + " failed: it has no result");
  if (state != PointState::succeeded)
    throw conflict("point " + std::to_string(index) + " has not finished");
  if (auto stored = store_.point_result(id, index)) return *stored;
  // keep = summary: the same spec solves to the same result, bit for bit.
  const ProblemSpec spec = codec::parse_problem(e->sweep.point_spec(index));
  return dump(codec::to_json(solve(spec)));
}

std::int64_t SweepService::stored_point_bytes(const std::string& id) const {
  if (cluster_) {
    cluster_find(id);
    return store_.point_bytes(id);
  }
  {
    std::lock_guard lock(mu_);
    find(id);
  }
  return store_.point_bytes(id);
}

std::pair<SweepRemoval, json> SweepService::cancel_or_delete(const std::string& id) {
  if (cluster_) return cluster_cancel_or_delete(id);
  EntryPtr e;
  SweepRecord rec;
  bool remove = false;
  {
    std::lock_guard lock(mu_);
    e = find(id);
    if (is_finished(e->record.status) && e->settled()) {
      remove = true;
      sweeps_.erase(id);
      if (!e->record.idempotency_key.empty()) keys_.forget(e->record.idempotency_key);
    } else {
      // Waiting points are cancelled; running ones stop (their solves poll
      // `cancel`) and are cancelled too.
      for (std::size_t i = e->next; i < e->total(); ++i)
        if (e->state[i] == PointState::waiting) e->state[i] = PointState::cancelled;
      waiting_ -= e->waiting;
      e->cancelled += e->waiting;
      e->waiting = 0;
      e->cancel = true;
      e->record.status = JobStatus::cancelled;
      if (e->settled()) e->record.finished_ms = now_ms();
      rec = e->record;
    }
  }
  cv_finished_.notify_all();
  if (remove) {
    store_.remove_sweep(id);
    spdlog::info("sweep {} deleted", id);
    return {SweepRemoval::deleted, nullptr};
  }
  persist(rec);
  spdlog::info("sweep {} cancelled", id);
  std::lock_guard lock(mu_);
  if (e->settled()) request_prune();
  return {SweepRemoval::cancelled, e->view(true)};
}

bool SweepService::has_point() {
  std::lock_guard lock(mu_);
  return cluster_ ? cluster_has_point() : waiting_ > 0;
}

bool SweepService::run_point(const std::atomic<bool>& preempt) {
  if (cluster_) return cluster_run_point(preempt);
  EntryPtr e;
  std::size_t index = 0;
  std::optional<SweepRecord> started;
  {
    std::lock_guard lock(mu_);
    for (auto& [id, s] : sweeps_)  // the oldest sweep first
      if (s->waiting > 0) {
        e = s;
        break;
      }
    if (!e) return false;
    while (e->state[e->next] != PointState::waiting) ++e->next;
    index = e->next++;
    e->state[index] = PointState::running;
    --e->waiting;
    --waiting_;
    ++e->running;
    if (e->done_since == 0 && e->since == std::chrono::steady_clock::time_point{})
      e->since = std::chrono::steady_clock::now();
    if (e->record.status == JobStatus::queued) {
      e->record.status = JobStatus::running;
      e->record.started_ms = now_ms();
      started = e->record;
    }
  }
  if (started) {
    persist(*started);
    spdlog::info("sweep {} running", started->id);
  }

  const auto t0 = std::chrono::steady_clock::now();
  PointOutcome outcome =
      otoc::server::run_point(e->sweep, index,
                              with_deadline(
                                  [&] {
                                    if (e->cancel) return StopRequest::cancel;
                                    return preempt ? StopRequest::preempt : StopRequest::none;
                                  },
                                  limits_.point_timeout),
                              limits_.point_timeout, limits_.budget.solve_threads);
  auto* solved = std::get_if<PointEnd>(&outcome);
  if (!solved) {
    // Cancelled: nothing to keep. Preempted: waiting again, with no row, so
    // that the next start solves it.
    const bool cancelled = std::holds_alternative<Cancelled>(outcome);
    std::optional<SweepRecord> ended;
    {
      std::lock_guard lock(mu_);
      --e->running;
      if (cancelled) {
        e->state[index] = PointState::cancelled;
        ++e->cancelled;
        ended = settle(e);
      } else {
        e->state[index] = PointState::waiting;
        e->next = std::min(e->next, index);
        ++e->waiting;
        ++waiting_;
      }
    }
    spdlog::info("sweep {} point {} stopped after {:.3f} s ({})", e->record.id, index,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
                 cancelled ? "cancelled" : "left to solve again");
    if (ended) store_end(std::move(*ended));
    return true;
  }
  metrics_.point_finished(
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  // The point goes to the store's next group commit and the worker goes on
  // to the next point: the fsync is the store's writer's, not the worker's.
  // The point shows once it is durable (point_committed), so a point a
  // client has seen is never lost; one lost to kill -9 before its commit
  // runs again on restart, to the same numbers.
  PointRecord point{index, solved->ok ? JobStatus::succeeded : JobStatus::failed,
                    dump(solved->row)};
  std::string row = point.row;
  {
    std::lock_guard lock(mu_);
    ++committing_;
  }
  store_.finish_point(
      e->record.id, std::move(point), std::move(solved->result),
      [this, e, index, ok = solved->ok, row = std::move(row)](std::exception_ptr err) mutable {
        point_committed(e, index, ok, std::move(row), err);
      });
  return true;
}

std::optional<SweepRecord> SweepService::settle(const EntryPtr& e) {
  if (!e->settled() || e->record.finished_ms != 0) return std::nullopt;
  if (!e->cancel) e->record.status = e->succeeded ? JobStatus::succeeded : JobStatus::failed;
  e->record.finished_ms = now_ms();
  ++committing_;  // the end, queued behind the sweep's points
  request_prune();
  return e->record;
}

void SweepService::store_end(SweepRecord ended) {
  cv_finished_.notify_all();
  spdlog::info("sweep {} {}", ended.id, name(ended.status));
  // Queued, not waited for (this may be the writer's thread). A kill -9
  // before it commits leaves every point stored and start() ends the sweep.
  const std::string id = ended.id;
  store_.update_sweep(std::move(ended), [this, id](std::exception_ptr end_err) {
    if (end_err) spdlog::error("sweep {}: cannot store its end", id);
    std::lock_guard lock(mu_);
    --committing_;
    cv_committed_.notify_all();
  });
}

void SweepService::point_committed(const EntryPtr& e, std::size_t index, bool ok, std::string row,
                                   std::exception_ptr err) {
  if (err) {
    try {
      std::rethrow_exception(err);
    } catch (const std::exception& ex) {
      spdlog::error("sweep {} point {}: cannot store it: {}", e->record.id, index, ex.what());
    }
  }
  std::optional<SweepRecord> ended;
  {
    std::lock_guard lock(mu_);
    e->rows[index] = std::move(row);
    e->state[index] = ok ? PointState::succeeded : PointState::failed;
    ++(ok ? e->succeeded : e->failed);
    --e->running;
    ++e->done_since;
    ended = settle(e);
  }
  if (ended) store_end(std::move(*ended));
  std::lock_guard lock(mu_);
  --committing_;
  cv_committed_.notify_all();
}

std::map<JobStatus, std::size_t> SweepService::counts_by_status() const {
  if (cluster_) return cluster_->sweep_counts();
  std::lock_guard lock(mu_);
  std::map<JobStatus, std::size_t> out;
  for (auto s : kJobStatuses) out[s] = 0;
  for (const auto& [id, e] : sweeps_) ++out[e->record.status];
  return out;
}

}  // namespace otoc::server
