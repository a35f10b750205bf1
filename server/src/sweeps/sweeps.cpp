#include "sweeps.hpp"

#include <spdlog/spdlog.h>

#include "admission.hpp"
#include "errors.hpp"
#include "ids.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/codec/provenance.hpp"
#include "otoc/cost.hpp"
#include "otoc/solver.hpp"
#include "run_solve.hpp"

namespace otoc::server {

using nlohmann::json;
using nlohmann::ordered_json;

SweepService::SweepService(Engine& engine, Metrics& metrics, SweepLimits limits)
    : engine_(engine), metrics_(metrics), limits_(limits) {
  engine_.subscribe(this);
}

std::shared_ptr<const codec::Sweep> SweepService::document(const SweepRecord& r) const {
  {
    std::lock_guard lock(mu_);
    if (auto it = documents_.find(r.id); it != documents_.end()) return it->second;
  }
  auto parsed = std::make_shared<const codec::Sweep>(codec::parse_sweep(json::parse(r.document)));
  std::lock_guard lock(mu_);
  if (documents_.size() >= 64) documents_.clear();  // a cache, not a registry
  return documents_.emplace(r.id, std::move(parsed)).first->second;
}

EngineSweep SweepService::find(const std::string& id) const {
  auto s = engine_.sweep(id);
  if (!s) throw not_found("no sweep with id '" + id + "'");
  return std::move(*s);
}

json SweepService::view(const EngineSweep& s, bool detail) const {
  const SweepRecord& r = s.record;
  // Held here: the cache may drop or replace its entry meanwhile (a
  // replayed submission parses it before the first one stores its own).
  const std::shared_ptr<const codec::Sweep> held = document(r);
  const codec::Sweep& sweep = *held;
  const std::size_t done = s.succeeded + s.failed, total = r.points;
  const std::size_t left = total - std::min(total, done);
  // A claimed chunk solves a point at a time on each worker of its node.
  const std::size_t running = r.finished_ms ? 0 : std::min(left, s.running);
  const bool cancelled = r.status == JobStatus::cancelled;
  std::optional<double> rate;
  if (r.started_ms && done > 0) {
    const double seconds = double((r.finished_ms ? r.finished_ms : now_ms()) - r.started_ms) / 1000;
    if (seconds > 0) rate = double(done) / seconds;
  }
  json eta = nullptr;
  if (!is_finished(r.status) && rate && *rate > 0) eta = double(left) / *rate;
  json axes = json::array();
  for (const auto& a : sweep.axes) {
    json axis = {{"path", a.path}, {"spacing", codec::name(a.spacing)}, {"count", a.values.size()}};
    if (detail) axis["values"] = a.values;
    axes.push_back(std::move(axis));
  }
  auto time = [](std::int64_t ms) { return ms ? json(iso8601(ms)) : json(nullptr); };
  // What a list of sweeps names each by: the preset its base was given as
  // (null for a spec), and its problem.
  const json request = json::parse(r.request, nullptr, false);
  const json* preset = request.is_object() && request.contains("base") &&
                               request["base"].is_object() && request["base"].contains("preset")
                           ? &request["base"]["preset"]
                           : nullptr;
  json out = {{"id", r.id},
              {"status", name(r.status)},
              {"problem", sweep.base.value("problem", "")},
              {"preset", preset && preset->is_string() ? *preset : json(nullptr)},
              {"created_at", time(r.created_ms)},
              {"started_at", time(r.started_ms)},
              {"finished_at", time(r.finished_ms)},
              {"mode", sweep.mode == codec::SweepMode::grid ? "grid" : "zip"},
              {"keep", sweep.keep == codec::SweepKeep::full ? "full" : "summary"},
              {"axes", std::move(axes)},
              {"points", total},
              {"counts",
               {{"queued", cancelled ? 0 : left - running},
                {"running", running},
                {"succeeded", s.succeeded},
                {"failed", s.failed},
                {"cancelled", cancelled ? left - running : 0}}},
              {"progress",
               {{"done", done},
                {"total", total},
                {"fraction", total ? double(done) / double(total) : 1.0}}},
              {"points_per_second", rate ? json(*rate) : json(nullptr)},
              {"eta_seconds", eta},
              {"cancel_requested", cancelled}};
  if (detail) out["document"] = codec::to_json(sweep);
  return out;
}

SweepSubmission SweepService::submit(const json& request, codec::Sweep sweep,
                                     const std::string& key) {
  {
    auto over = over_budget(sweep, limits_.budget);
    std::lock_guard lock(mu_);
    admit_check(std::move(over), accepting_);
  }
  EngineSweep s;
  SweepRecord& r = s.record;
  r.id = new_job_id();
  r.request = dump(request);
  r.document = dump(codec::to_json(sweep));
  r.idempotency_key = key;
  r.created_ms = now_ms();
  r.points = sweep.points();
  // Durable, and every node's workers woken. The points waiting to run have
  // a bound of their own, as queued jobs do: the documented 100,000-point
  // sweep fits, twenty of them do not.
  const QueueBound bound{"sweep point", engine_.node().max_queued_points, "--max-queued-points",
                         30};
  if (const auto earlier = admitted(engine_.insert_sweep(r), r, "sweep", bound, r.points))
    return {view(find(earlier->id), true), earlier->id, true};
  {
    std::lock_guard lock(mu_);
    documents_[r.id] = std::make_shared<const codec::Sweep>(std::move(sweep));
  }
  metrics_.sweep_submitted();
  spdlog::info("sweep {} queued: {} point(s) in chunks of {}", r.id, r.points,
               chunk_points(r.points));
  return {view(s, true), r.id, false};
}

json SweepService::status(const std::string& id, bool detail) const {
  return view(find(id), detail);
}

bool SweepService::finished(const std::string& id) const {
  return find(id).record.finished_ms != 0;  // set once settled
}

void SweepService::wait_finished(std::chrono::milliseconds timeout) const {
  std::unique_lock lock(mu_);
  cv_finished_.wait_for(lock, timeout);
}

json SweepService::list(const std::set<JobStatus>& statuses, std::size_t limit,
                        const std::string& cursor) const {
  auto rows = engine_.sweeps(statuses, limit + 1, cursor);
  json items = json::array();
  json next = nullptr;
  for (const auto& s : rows) {
    if (items.size() == limit) {
      next = items.back()["id"];
      break;
    }
    items.push_back(view(s, false));
  }
  return {{"sweeps", std::move(items)}, {"next_cursor", std::move(next)}};
}

SweepService::TableCopy SweepService::copy_table(const std::string& id,
                                                 const std::vector<std::string>& wanted) const {
  TableCopy t;
  t.columns = codec::point_columns(*document(find(id).record));
  if (!wanted.empty()) {
    for (const auto& c : wanted)
      if (std::find(t.columns.begin(), t.columns.end(), c) == t.columns.end())
        throw bad_request("columns: '" + c + "' is not a column of this sweep's table");
    t.columns = wanted;
  }
  for (auto& p : engine_.sweep_points(id)) t.rows.push_back(std::move(p.row));
  return t;
}

SweepService::Pieces SweepService::table(const std::string& id,
                                         const std::vector<std::string>& wanted, bool csv,
                                         const std::function<void(double)>& admit) const {
  // About a row's text and its share of the answer's, per point.
  if (admit) admit(2.0 * 512 * static_cast<double>(find(id).record.points));
  auto t = std::make_shared<TableCopy>(copy_table(id, wanted));
  if (csv) {
    auto next_row = std::make_shared<std::size_t>(0);
    auto header = std::make_shared<bool>(true);
    return [t, next_row, header](std::string& out) {
      if (*header) {
        *header = false;
        out += codec::csv_header(t->columns);
        return true;
      }
      if (*next_row >= t->rows.size()) return false;
      for (std::size_t end = std::min(t->rows.size(), *next_row + 512); *next_row < end;
           ++*next_row) {
        std::string& text = t->rows[*next_row];
        out += codec::csv_row(ordered_json::parse(text), t->columns);
        std::string().swap(text);
      }
      return true;
    };
  }
  // Each row parsed once; each column's values as the text of its array.
  auto cells = std::make_shared<std::vector<std::string>>(t->columns.size());
  for (auto& text : t->rows) {
    const auto row = ordered_json::parse(text);
    std::string().swap(text);
    for (std::size_t c = 0; c < t->columns.size(); ++c) {
      std::string& col = (*cells)[c];
      if (!col.empty()) col += ',';
      const auto it = row.find(t->columns[c]);
      col += it == row.end() ? "null" : it->dump(-1, ' ', false, json::error_handler_t::replace);
    }
  }
  t->rows.clear();
  t->rows.shrink_to_fit();
  auto next_col = std::make_shared<std::size_t>(0);
  return [t, cells, next_col](std::string& out) {
    const std::size_t c = (*next_col)++;
    if (c > t->columns.size()) return false;
    if (c == t->columns.size()) {
      out += "}}";
      return true;
    }
    out += c == 0 ? "{\"columns\":{" : ",";
    out += ordered_json(t->columns[c]).dump(-1, ' ', false, json::error_handler_t::replace);
    out += ":[";
    out += (*cells)[c];
    out += ']';
    std::string().swap((*cells)[c]);
    return true;
  };
}

json SweepService::point(const std::string& id, std::size_t index) const {
  const EngineSweep s = find(id);
  if (index >= s.record.points)
    throw not_found("sweep " + id + " has no point " + std::to_string(index) + " (it has " +
                    std::to_string(s.record.points) + ")");
  const auto stored = engine_.sweep_point(id, index);
  const char* status = stored                                    ? name(stored->status)
                       : s.record.status == JobStatus::cancelled ? "cancelled"
                                                                 : "queued";
  return {{"index", index},
          {"status", status},
          {"spec", document(s.record)->point_spec(index)},
          {"summary", stored ? json::parse(stored->row) : json(nullptr)}};
}

std::string SweepService::point_result(const std::string& id, std::size_t index,
                                       const std::function<void(double)>& admit,
                                       const std::function<StopRequest()>& stop) const {
  const EngineSweep s = find(id);
  if (index >= s.record.points)
    throw not_found("sweep " + id + " has no point " + std::to_string(index));
  const auto stored = engine_.sweep_point(id, index);
  if (!stored) throw conflict("point " + std::to_string(index) + " has not finished");
  if (stored->status != JobStatus::succeeded)
    throw conflict("point " + std::to_string(index) + " failed: it has no result");
  if (auto full = engine_.point_result(id, index)) return *full;
  // keep = summary: the same spec solves to the same result, bit for bit
  // (a multi-start's result does not depend on its threads).
  ProblemSpec spec = codec::parse_problem(document(s.record)->point_spec(index));
  const unsigned threads = solve_threads(spec.solver, limits_.budget.solve_threads);
  if (!spec.solver.starts.empty()) spec.solver.threads = static_cast<int>(threads);
  if (admit) admit(estimate_cost(spec, threads).peak_bytes);
  StopRequest stopped = StopRequest::none;
  SolveHooks hooks;
  hooks.cancel_requested = [&] {
    if (stopped == StopRequest::none && stop) stopped = stop();
    return stopped != StopRequest::none;
  };
  SolveResult solved = solve(spec, hooks);
  if (stopped == StopRequest::timeout)
    throw unavailable("read-timeout",
                      "solving point " + std::to_string(index) +
                          " again took longer than --job-timeout allows (this sweep keeps "
                          "summaries only); retry later",
                      30);
  if (stopped != StopRequest::none)
    throw unavailable(
        "read-stopped",
        "the solve of point " + std::to_string(index) + " stopped (its client went away)", 1);
  return dump(codec::to_json(solved, codec::provenance(spec)));
}

std::int64_t SweepService::stored_point_bytes(const std::string& id) const {
  find(id);
  return engine_.point_bytes(id);
}

std::pair<Removal, json> SweepService::cancel_or_delete(const std::string& id) {
  EngineSweep after;
  switch (engine_.cancel_or_delete_sweep(id, after)) {
    case Removal::missing: throw not_found("no sweep with id '" + id + "'");
    case Removal::deleted: spdlog::info("sweep {} deleted", id); return {Removal::deleted, nullptr};
    default: break;
  }
  cancel_heard(id);  // this node's chunks stop now, not when a notice comes back
  cv_finished_.notify_all();
  spdlog::info("sweep {} cancelled", id);
  return {Removal::cancelled, view(after, true)};
}

std::map<JobStatus, std::size_t> SweepService::counts_by_status() const {
  return engine_.sweep_counts();
}

}  // namespace otoc::server
