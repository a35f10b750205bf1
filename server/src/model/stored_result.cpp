#include "stored_result.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "job.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/solver.hpp"

namespace otoc::server {

using nlohmann::json;

namespace {

// Every array of a result that replay() gives back, in one list.
template <class R, class Fn>
void for_each_array(R& r, Fn&& fn) {
  for (auto* t : {&r.trajectory, &r.after}) fn(t->t), fn(t->x), fn(t->n), fn(t->o);
  fn(r.u), fn(r.lambda_x), fn(r.lambda_n), fn(r.lambda_o);
  fn(r.switching_function), fn(r.switching_times);
}

}  // namespace

StoredResult compact(const SolveResult& r) {
  json history = json::array();
  for (const auto& rec : r.history) history.push_back(codec::to_json(rec));
  json doc = {{"coordinates", name(r.coordinates)},
              {"status", name(r.status)},
              {"J", r.J},
              {"theta", r.theta},
              {"gradient_norm", r.gradient_norm},
              {"convergence", name(r.convergence)},
              {"convergence_reason", r.convergence_reason},
              {"history", std::move(history)},
              {"stats", codec::to_json(r.stats)},
              {"warnings", r.warnings}};
  if (!r.breakdown.empty()) doc["breakdown"] = r.breakdown;
  // A floor's multipliers are the solver's, not a function of u: kept.
  if (r.constraints) doc["constraints"] = codec::to_json(*r.constraints);
  // A multi-start's outcomes; each guess is the spec's solver.starts[i].
  if (!r.starts.empty()) {
    json starts = json::array();
    for (const StartOutcome& s : r.starts)
      starts.push_back({{"solved", s.solved},
                        {"J", s.J},
                        {"theta", s.theta},
                        {"gradient_norm", s.gradient_norm},
                        {"status", name(s.status)},
                        {"iterations", s.iterations}});
    doc["starts"] = std::move(starts);
  }
  return {"", dump(doc), r.u};
}

Expanded expand(const ProblemSpec& spec, const StoredResult& stored) {
  const json doc = json::parse(stored.doc);
  Expanded out;
  SolveResult& r = out.result;
  auto coordinates = parse_coordinates(doc.at("coordinates").get<std::string>());
  auto status = parse_solve_status(doc.at("status").get<std::string>());
  if (!coordinates || !status) throw std::invalid_argument("unknown coordinates or status");
  r.coordinates = *coordinates;
  r.status = *status;
  r.J = doc.at("J").get<double>();
  r.theta = doc.at("theta").get<double>();
  out.gradient_norm_known = doc.contains("gradient_norm");
  if (out.gradient_norm_known) r.gradient_norm = doc.at("gradient_norm").get<double>();
  r.breakdown = doc.value("breakdown", "");
  for (const auto& it : doc.at("history")) r.history.push_back(codec::parse_iteration(it));
  r.stats = codec::parse_stats(doc.at("stats"));
  r.warnings = doc.at("warnings").get<std::vector<std::string>>();
  if (const auto it = doc.find("convergence"); it != doc.end()) {
    const auto verdict = parse_convergence(it->get<std::string>());
    if (!verdict) throw std::invalid_argument("unknown convergence");
    r.convergence = *verdict;
    r.convergence_reason = doc.at("convergence_reason").get<std::string>();
  }
  if (const auto it = doc.find("starts"); it != doc.end()) {
    if (it->size() != spec.solver.starts.size())
      throw std::invalid_argument("stored starts do not match the spec's solver.starts");
    for (std::size_t i = 0; i < it->size(); ++i) {
      const json& s = (*it)[i];
      StartOutcome o;
      o.guess = spec.solver.starts[i];
      o.solved = s.at("solved").get<bool>();
      o.J = s.at("J").get<double>();
      o.theta = s.at("theta").get<double>();
      o.gradient_norm = s.at("gradient_norm").get<double>();
      const auto st = parse_solve_status(s.at("status").get<std::string>());
      if (!st) throw std::invalid_argument("unknown start status");
      o.status = *st;
      o.iterations = s.at("iterations").get<int>();
      r.starts.push_back(std::move(o));
    }
  }
  if (const auto it = doc.find("constraints"); it != doc.end())
    r.constraints = codec::parse_constraints(*it);
  r.u = stored.u;
  replay(spec, r);  // and the sensitivities, along the same pass as the solve's
  if (!doc.contains("convergence")) {
    // Stored before the core judged convergence: judged now, by the same
    // rule, from what was kept (status, history, gradient_norm if it was).
    ConvergenceVerdict verdict = judge_stored(spec.solver, r, out.gradient_norm_known);
    r.convergence = verdict.verdict;
    r.convergence_reason = std::move(verdict.reason);
  }
  return out;
}

json result_json(const SolveResult& r, const std::optional<codec::Provenance>& provenance,
                 bool gradient_norm_known) {
  json doc = provenance ? codec::to_json(r, *provenance) : codec::to_json(r);
  if (!gradient_norm_known) doc["gradient_norm"] = nullptr;
  return doc;
}

// The document is codec::to_json of a copy whose arrays are each one marker
// number, so that the one serialiser decides every key, its order and
// whether it is there at all; each marker's text is then replaced by its
// array, written in slices by the same serialiser.
ResultWriter::ResultWriter(std::shared_ptr<const SolveResult> result,
                           const std::optional<codec::Provenance>& provenance,
                           bool gradient_norm_known, const std::function<void(json&)>& project)
    : result_(std::move(result)) {
  const SolveResult& r = *result_;
  SolveResult skeleton;  // the small parts; the arrays are markers below
  skeleton.coordinates = r.coordinates;
  skeleton.J = r.J;
  skeleton.theta = r.theta;
  skeleton.gradient_norm = r.gradient_norm;
  skeleton.starts = r.starts;
  skeleton.status = r.status;
  skeleton.breakdown = r.breakdown;
  skeleton.convergence = r.convergence;
  skeleton.convergence_reason = r.convergence_reason;
  skeleton.history = r.history;
  skeleton.stats = r.stats;
  skeleton.warnings = r.warnings;
  skeleton.constraints = r.constraints;
  skeleton.sensitivities = r.sensitivities;
  skeleton.sensitivities_of = r.sensitivities_of;
  std::vector<const std::vector<double>*> arrays;
  for_each_array(*result_, [&](const std::vector<double>& a) { arrays.push_back(&a); });
  std::vector<std::string> markers;
  std::size_t i = 0;
  for_each_array(skeleton, [&](std::vector<double>& a) {
    const bool present = !arrays[i]->empty();
    // Numbers no solve writes: -1.2345e+300, -1.2346e+300, ...
    const double marker = -(1.2345 + 0.0001 * double(i)) * 1e300;
    if (present) a.push_back(marker);
    markers.push_back(present ? dump(json(marker)) : std::string());
    ++i;
  });
  json doc = result_json(skeleton, provenance, gradient_norm_known);
  if (project) project(doc);
  const std::string text = dump(doc);
  // Split the text at each marker, in the order they occur.
  std::vector<std::pair<std::size_t, std::size_t>> found;  // position, array index
  for (std::size_t k = 0; k < markers.size(); ++k) {
    if (markers[k].empty()) continue;
    const std::string needle = "[" + markers[k] + "]";
    const auto at = text.find(needle);
    if (at == std::string::npos && project) continue;  // dropped by the projection
    if (at == std::string::npos || text.find(needle, at + 1) != std::string::npos)
      throw std::logic_error("result writer: a marker is missing or not unique");
    found.emplace_back(at, k);
  }
  std::sort(found.begin(), found.end());
  std::size_t from = 0;
  for (const auto& [at, k] : found) {
    texts_.push_back(text.substr(from, at + 1 - from));  // up to and with '['
    holes_.push_back(arrays[k]);
    from = at + 1 + markers[k].size();  // from the ']' on
  }
  texts_.push_back(text.substr(from));
}

bool ResultWriter::next(std::string& out) {
  constexpr std::size_t kSlice = 2048;  // numbers per piece, some 40 KB of text
  if (piece_ >= texts_.size()) return false;
  if (!in_hole_) {
    out += texts_[piece_];
    if (piece_ == holes_.size()) {
      ++piece_;  // the last text: done
      return true;
    }
    in_hole_ = true;
    offset_ = 0;
    return true;
  }
  const std::vector<double>& a = *holes_[piece_];
  const std::size_t end = std::min(a.size(), offset_ + kSlice);
  const std::string slice = dump(json(
      std::vector<double>(a.begin() + std::ptrdiff_t(offset_), a.begin() + std::ptrdiff_t(end))));
  if (offset_ > 0) out += ',';
  out.append(slice, 1, slice.size() - 2);  // without its brackets
  offset_ = end;
  if (offset_ >= a.size()) {
    in_hole_ = false;
    ++piece_;
  }
  return true;
}

std::string result_text(std::shared_ptr<const SolveResult> r) {
  ResultWriter w(std::move(r));
  std::string out;
  while (w.next(out)) {
  }
  return out;
}

}  // namespace otoc::server
