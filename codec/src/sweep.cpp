#include "otoc/codec/sweep.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <set>

#include "members.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/cost.hpp"
#include "otoc/solver.hpp"
#include "otoc/validate.hpp"
#include "results.hpp"
#include "specs.hpp"

namespace otoc::codec {
namespace {

using ordered_json = nlohmann::ordered_json;

// Errors of a nested document, re-pointed under `prefix`.
void collect_under(const std::string& prefix, const InvalidSpec& e,
                   std::vector<FieldError>& errors) {
  for (const auto& f : e.errors()) errors.push_back({prefix + f.pointer, f.message});
}

// True when pointer `a` is `b` or lies inside it (token-wise prefix).
bool within(const std::string& a, const std::string& b) {
  return a.compare(0, b.size(), b) == 0 && (a.size() == b.size() || a[b.size()] == '/');
}

bool finite_number(const json& v) { return v.is_number() && std::isfinite(v.get<double>()); }

// Sets `out` to the value of E named by `v`; false if it names none.
template <class E, std::size_t N>
bool choose(const json& v, const E (&values)[N], E& out) {
  for (E e : values)
    if (v == name(e)) return out = e, true;
  return false;
}

// A point's row says whether it has a summary (or the error that kept it from one).
constexpr const char* kPointStatuses[] = {"succeeded", "failed"};

// linspace / logspace: [from, to, count] into `axis.values`.
void expand_range(const json& spec, const std::string& ptr, AxisSpacing spacing, SweepAxis& axis,
                  std::vector<FieldError>& errors) {
  const bool log = spacing == AxisSpacing::log;
  if (!spec.is_array() || spec.size() != 3 || !finite_number(spec[0]) || !finite_number(spec[1]) ||
      !spec[2].is_number_integer()) {
    errors.push_back({ptr, "must be [from, to, count]: two finite numbers and an integer"});
    return;
  }
  const double from = spec[0].get<double>(), to = spec[1].get<double>();
  const auto count = spec[2].get<long long>();
  if (count < 1 || count > static_cast<long long>(kMaxSweepPoints)) {
    errors.push_back(
        {ptr + "/2", "count must be an integer in [1, " + std::to_string(kMaxSweepPoints) + "]"});
    return;
  }
  if (log && !(from > 0 && to > 0)) {
    errors.push_back({ptr, "logspace needs from > 0 and to > 0 (geometric spacing)"});
    return;
  }
  if (count == 1 && from != to) {
    errors.push_back({ptr + "/2", "a single value needs from = to"});
    return;
  }
  axis.values.reserve(static_cast<std::size_t>(count));
  const double a = log ? std::log10(from) : from, b = log ? std::log10(to) : to;
  for (long long i = 0; i < count; ++i) {
    double v = from;
    if (i == count - 1) {
      v = to;
    } else if (i > 0) {
      const double s = a + (b - a) * static_cast<double>(i) / static_cast<double>(count - 1);
      // Rounded to 15 significant digits, so that linspace(0.3, 0.9, 7)
      // holds 0.7 and not 0.7000000000000001: the table shows what was solved.
      char text[32];
      std::snprintf(text, sizeof text, "%.15g", log ? std::pow(10.0, s) : s);
      v = std::strtod(text, nullptr);
    }
    axis.values.emplace_back(v);
  }
}

// The number of values an axis declares, read off the document without
// expanding it; none when the axis is malformed (read_axes says how).
std::optional<std::size_t> declared_count(const json& ax) {
  if (!ax.is_object()) return std::nullopt;
  if (auto v = ax.find("values"); v != ax.end())
    return v->is_array() && !v->empty() ? std::optional<std::size_t>(v->size()) : std::nullopt;
  for (const char* key : {"linspace", "logspace"})
    if (auto r = ax.find(key); r != ax.end()) {
      if (!r->is_array() || r->size() != 3 || !(*r)[2].is_number_integer()) return std::nullopt;
      const auto count = (*r)[2].get<long long>();
      if (count < 1 || count > static_cast<long long>(kMaxSweepPoints)) return std::nullopt;
      return static_cast<std::size_t>(count);
    }
  return std::nullopt;
}

// The sweep's size from the axes' declared counts, before anything is
// expanded: a few numbers read, however large the axes would become.
void check_size(const json& doc, SweepMode mode, std::vector<FieldError>& errors) {
  const auto it = doc.find("axes");
  if (it == doc.end() || !it->is_array()) return;  // read_axes says so
  if (it->size() > kMaxSweepAxes) {
    errors.push_back({"/axes", "holds " + std::to_string(it->size()) + " axes; at most " +
                                   std::to_string(kMaxSweepAxes)});
    return;
  }
  double points = 1, values = 0;
  std::optional<std::size_t> first;
  for (std::size_t a = 0; a < it->size(); ++a) {
    const auto count = declared_count((*it)[a]);
    if (!count) continue;
    values += static_cast<double>(*count);
    if (mode == SweepMode::zip) {
      if (!first) {
        first = *count;
      } else if (*count != *first) {
        errors.push_back({"/axes/" + std::to_string(a),
                          "has " + std::to_string(*count) + " values; zip needs as many as " +
                              "/axes/0 (" + std::to_string(*first) + ")"});
      }
    } else {
      points *= static_cast<double>(*count);
    }
  }
  if (mode == SweepMode::grid && points > static_cast<double>(kMaxSweepPoints)) {
    char text[160];
    std::snprintf(text, sizeof text, "the grid has %.0f points; at most %zu", points,
                  kMaxSweepPoints);
    errors.push_back({"/axes", text});
  }
  if (values > static_cast<double>(kMaxSweepValues))
    errors.push_back({"/axes", "the axes hold " + std::to_string(static_cast<long long>(values)) +
                                   " values in all; at most " + std::to_string(kMaxSweepValues)});
}

void read_axes(const json& doc, const json& base, Sweep& sweep, std::vector<FieldError>& errors) {
  const auto it = doc.find("axes");
  if (it == doc.end()) return errors.push_back({"/axes", "is required: a list of axes"});
  if (!it->is_array() || it->empty())
    return errors.push_back({"/axes", "must be a non-empty array of axes"});
  std::set<std::string> paths;
  for (std::size_t a = 0; a < it->size(); ++a) {
    const json& ax = (*it)[a];
    const std::string ptr = "/axes/" + std::to_string(a);
    SweepAxis axis;
    if (!ax.is_object()) {
      errors.push_back({ptr, "must be an object {path, values | linspace | logspace}"});
      continue;
    }
    int generators = 0;
    for (const auto& [key, value] : ax.items()) {
      if (key == "values" || key == "linspace" || key == "logspace")
        ++generators;
      else if (key != "path")
        errors.push_back(
            {ptr + "/" + key, "unknown field (allowed: path, values, linspace, logspace)"});
    }
    if (!ax.contains("path") || !ax["path"].is_string()) {
      errors.push_back({ptr + "/path", "is required: a JSON pointer into the spec"});
    } else {
      axis.path = ax["path"].get<std::string>();
      bool names_field = false;
      try {
        names_field = !axis.path.empty() && base.contains(json::json_pointer(axis.path));
      } catch (const json::exception&) {
      }
      if (!names_field)
        errors.push_back({ptr + "/path", "'" + axis.path + "' names no field of the spec"});
      else if (paths.count(axis.path))
        errors.push_back({ptr + "/path", "'" + axis.path + "' is already an axis"});
      else
        for (const auto& other : paths)
          if (within(axis.path, other) || within(other, axis.path))
            errors.push_back(
                {ptr + "/path", "'" + axis.path + "' overlaps the axis '" + other + "'"});
      paths.insert(axis.path);
    }
    if (generators != 1) {
      errors.push_back({ptr, "needs exactly one of values, linspace, logspace"});
      continue;
    }
    if (ax.contains("values")) {
      const json& v = ax["values"];
      if (!v.is_array() || v.empty())
        errors.push_back({ptr + "/values", "must be a non-empty array"});
      else if (v.size() > kMaxSweepPoints)
        errors.push_back(
            {ptr + "/values", "holds more than " + std::to_string(kMaxSweepPoints) + " values"});
      else
        axis.values.assign(v.begin(), v.end());
    } else {
      axis.spacing = ax.contains("linspace") ? AxisSpacing::linear : AxisSpacing::log;
      const char* key = name(axis.spacing);
      expand_range(ax[key], ptr + "/" + key, axis.spacing, axis, errors);
    }
    sweep.axes.push_back(std::move(axis));
  }
}

// Where an invalid point's error is reported: the value of the axis whose
// field the error names, or the axes as a whole.
FieldError blame(const Sweep& sweep, const std::vector<std::size_t>& at, const FieldError& e,
                 const std::vector<json>& sources) {
  for (std::size_t a = 0; a < sweep.axes.size(); ++a) {
    const SweepAxis& axis = sweep.axes[a];
    if (!within(e.pointer, axis.path) && !within(axis.path, e.pointer)) continue;
    std::string ptr = "/axes/" + std::to_string(a) + "/" + name(axis.spacing);
    if (axis.spacing == AxisSpacing::values) ptr += "/" + std::to_string(at[a]);
    std::string where = axis.spacing == AxisSpacing::values
                            ? ""
                            : " (value " + std::to_string(at[a]) + ", " + sources[a].dump() + ")";
    return {ptr, e.pointer + ": " + e.message + where};
  }
  std::string values;
  for (std::size_t a = 0; a < sweep.axes.size(); ++a)
    values += (a ? ", " : "") + sweep.axes[a].path + " = " + sweep.axes[a].values[at[a]].dump();
  return {"/axes", "the point " + values + " is invalid: " + e.pointer + ": " + e.message};
}

}  // namespace
FieldError blame_point(const Sweep&, std::size_t, const FieldError&);
namespace {

// Every point's spec validated, and the sweep's cost added up on the way.
void validate_points(Sweep& sweep, unsigned max_threads, std::vector<FieldError>& errors) {
  constexpr std::size_t kMaxErrors = 20;
  std::set<std::string> reported;
  const std::size_t n = sweep.points();
  SweepCost& c = sweep.cost;
  c = {};
  const bool continued = sweep.warm_start != WarmStart::cold;
  if (continued)
    for (std::size_t a = 0; a < sweep.axes.size(); ++a)
      for (const char* guess : {"/solver/initial_guess", "/solver/starts"})
        if (within(sweep.axes[a].path, guess) || within(guess, sweep.axes[a].path))
          errors.push_back({"/axes/" + std::to_string(a) + "/path",
                            "warm_start \"" + std::string(name(sweep.warm_start)) +
                                "\" sets each point's start: an axis cannot set " + guess});
  long intervals = -1;
  for (std::size_t i = 0; i < n && errors.size() < kMaxErrors; ++i) {
    try {
      const ProblemSpec spec = parse_problem(sweep.point_spec(i));
      const SolveCost one = estimate_cost(spec, max_threads);
      if (continued) {
        // A predecessor's control is a start only on the same grid.
        const long here = grid_intervals(spec.horizon, spec.solver.dt);
        if (!spec.solver.starts.empty()) {
          errors.push_back({"/warm_start",
                            "continuation needs one start per point: the base's "
                            "solver.starts is a multi-start"});
          break;
        }
        if (intervals >= 0 && here != intervals) {
          errors.push_back(blame_point(
              sweep, i,
              {"/solver/dt", "warm_start \"" + std::string(name(sweep.warm_start)) +
                                 "\" continues each point from another's control: every "
                                 "point needs the same grid (horizon / solver.dt), here " +
                                 std::to_string(here) + " intervals against " +
                                 std::to_string(intervals)}));
          break;
        }
        intervals = here;
        c.start_bytes += static_cast<double>(here) * kResultBytesPerValue;
      }
      c.work += one.work;
      if (one.work > c.point_work) c.point_work = one.work, c.longest = i;
      const double kept = point_kept_bytes(sweep.keep, one);
      const double bytes = point_peak_bytes(sweep.keep, one);
      if (bytes > c.point_bytes) c.point_bytes = bytes, c.heaviest = i;
      c.keep_bytes += kept;
      if (kept > c.point_keep_bytes) c.point_keep_bytes = kept, c.heaviest_kept = i;
    } catch (const InvalidSpec& e) {
      for (const auto& f : e.errors()) {
        FieldError b = blame_point(sweep, i, f);
        if (reported.insert(b.pointer + "\n" + b.message).second && errors.size() < kMaxErrors)
          errors.push_back(std::move(b));
      }
    }
  }
}

}  // namespace

double point_kept_bytes(SweepKeep keep, const SolveCost& c) {
  return keep == SweepKeep::full ? c.result_values * kResultBytesPerValue : 0;
}

double point_peak_bytes(SweepKeep keep, const SolveCost& c) {
  return c.peak_bytes + (keep == SweepKeep::full ? c.result_values * kResultTreeBytesPerValue : 0) +
         point_kept_bytes(keep, c);
}

std::size_t Sweep::points() const {
  if (axes.empty()) return 0;
  if (mode == SweepMode::zip) return axes.front().values.size();
  std::size_t n = 1;
  for (const auto& a : axes) n *= a.values.size();
  return n;
}

std::vector<std::size_t> Sweep::coordinates(std::size_t index) const {
  std::vector<std::size_t> at(axes.size());
  if (mode == SweepMode::zip) {
    for (auto& c : at) c = index;
    return at;
  }
  for (std::size_t a = axes.size(); a-- > 0;) {
    at[a] = index % axes[a].values.size();
    index /= axes[a].values.size();
  }
  return at;
}

json Sweep::point_spec(std::size_t index) const {
  json spec = base;
  const auto at = coordinates(index);
  for (std::size_t a = 0; a < axes.size(); ++a)
    spec[json::json_pointer(axes[a].path)] = axes[a].values[at[a]];
  return spec;
}

json expand_preset(const json& body, const std::string& kind) {
  if (!body.is_object() || !body.contains("preset")) return body;
  std::vector<FieldError> errors;
  for (const auto& [key, value] : body.items())
    if (key != "preset" && key != "overrides")
      errors.push_back(
          {"/" + key, "unknown field next to \"preset\" (allowed: preset, overrides)"});
  const Preset* preset = nullptr;
  if (!body["preset"].is_string()) {
    errors.push_back({"/preset", "must be a preset name (string)"});
  } else if (preset = find_preset(body["preset"].get<std::string>()); !preset) {
    errors.push_back({"/preset", "no preset named '" + body["preset"].get<std::string>() +
                                     "' (see `otoc presets` or GET /api/v1/presets)"});
  } else if (preset->kind != kind) {
    errors.push_back({"/preset", "preset '" + preset->name + "' is a " + preset->kind +
                                     " preset; a " + kind + " preset is needed here"});
  }
  if (body.contains("overrides") && !body["overrides"].is_object())
    errors.push_back({"/overrides", "must be an object (a JSON merge patch of the spec)"});
  if (!errors.empty()) throw InvalidSpec(std::move(errors));
  json spec = preset->spec;
  if (body.contains("overrides")) spec.merge_patch(body["overrides"]);
  return spec;
}

Sweep parse_sweep(const json& doc, unsigned max_threads) {
  if (!doc.is_object()) throw InvalidSpec("", "a sweep must be a JSON object {base, axes, mode}");
  std::vector<FieldError> errors;
  Sweep sweep;
  for (const auto& [key, value] : doc.items())
    if (key != "base" && key != "axes" && key != "mode" && key != "keep" && key != "warm_start")
      errors.push_back({"/" + key, "unknown field (allowed: base, axes, mode, keep, warm_start)"});
  if (!doc.contains("base")) {
    errors.push_back({"/base", "is required: a problem spec or {\"preset\", \"overrides\"}"});
  } else {
    try {
      sweep.base = to_json(parse_problem(doc["base"]));
    } catch (const InvalidSpec& e) {
      collect_under("/base", e, errors);
    }
  }
  if (auto m = doc.find("mode"); m != doc.end() && !choose(*m, kSweepModes, sweep.mode))
    errors.push_back({"/mode", "must be \"grid\" or \"zip\""});
  if (auto k = doc.find("keep"); k != doc.end() && !choose(*k, kSweepKeeps, sweep.keep))
    errors.push_back({"/keep", "must be \"summary\" or \"full\""});
  if (auto w = doc.find("warm_start"); w != doc.end() && !choose(*w, kWarmStarts, sweep.warm_start))
    errors.push_back({"/warm_start", "must be \"cold\", \"continuation\" or \"both\""});
  check_size(doc, sweep.mode, errors);
  if (!errors.empty()) throw InvalidSpec(std::move(errors));
  if (!sweep.base.is_null()) read_axes(doc, sweep.base, sweep, errors);
  if (!errors.empty()) throw InvalidSpec(std::move(errors));
  validate_points(sweep, max_threads, errors);
  if (!errors.empty()) throw InvalidSpec(std::move(errors));
  return sweep;
}

const char* name(SweepMode m) { return m == SweepMode::grid ? "grid" : "zip"; }
const char* name(SweepKeep k) { return k == SweepKeep::summary ? "summary" : "full"; }

const char* name(WarmStart w) {
  switch (w) {
    case WarmStart::cold: return "cold";
    case WarmStart::continuation: return "continuation";
    case WarmStart::both: return "both";
  }
  return "cold";
}

std::size_t Sweep::chain_length() const {
  if (warm_start == WarmStart::cold || axes.empty()) return 1;
  return mode == SweepMode::zip ? points() : axes.back().values.size();
}

std::size_t Sweep::chains() const { return points() / chain_length(); }

std::size_t chain_length(const json& doc) {
  WarmStart w = WarmStart::cold;
  SweepMode m = SweepMode::grid;
  if (auto it = doc.find("warm_start"); it != doc.end()) choose(*it, kWarmStarts, w);
  if (auto it = doc.find("mode"); it != doc.end()) choose(*it, kSweepModes, m);
  const auto axes = doc.find("axes");
  if (w == WarmStart::cold || axes == doc.end() || !axes->is_array() || axes->empty()) return 1;
  // zip: every axis has the points' count; grid: the last is the fastest.
  return declared_count(m == SweepMode::zip ? axes->front() : axes->back()).value_or(1);
}

const char* name(AxisSpacing s) {
  switch (s) {
    case AxisSpacing::values: return "values";
    case AxisSpacing::linear: return "linspace";
    case AxisSpacing::log: return "logspace";
  }
  return "values";
}

json to_json(const Sweep& s) {
  json axes = json::array();
  for (const auto& a : s.axes) {
    if (a.spacing == AxisSpacing::values) {
      axes.push_back({{"path", a.path}, {"values", a.values}});
    } else {
      axes.push_back({{"path", a.path},
                      {name(a.spacing), {a.values.front(), a.values.back(), a.values.size()}}});
    }
  }
  json doc = {
      {"base", s.base}, {"axes", std::move(axes)}, {"mode", name(s.mode)}, {"keep", name(s.keep)}};
  // A cold sweep's document stays as it was before warm starts existed.
  if (s.warm_start != WarmStart::cold) doc["warm_start"] = name(s.warm_start);
  return doc;
}

FieldError blame_point(const Sweep& sweep, std::size_t index, const FieldError& e) {
  const auto at = sweep.coordinates(index);
  std::vector<json> sources;
  for (std::size_t a = 0; a < sweep.axes.size(); ++a)
    sources.push_back(sweep.axes[a].values[at[a]]);
  return blame(sweep, at, e, sources);
}

namespace {

// A sensitivity's column: "dJ:" and the parameter's pointer.
std::string sensitivity_column(Parameter p) { return std::string("dJ:") + parameter_pointer(p); }

// The dJ columns of a sweep whose base asks for sensitivities: one per
// parameter of the base's problem kind, in kParameters order.
std::vector<Parameter> swept_sensitivities(const Sweep& s) {
  std::vector<Parameter> out;
  const json* solver = s.base.contains("solver") ? &s.base["solver"] : nullptr;
  if (!solver || !solver->contains("sensitivities") || !(*solver)["sensitivities"].get<bool>())
    return out;
  ProblemKind kind = ProblemKind::incentive;
  for (ProblemKind k : kProblemKinds)
    if (s.base.value("problem", "") == name(k)) kind = k;
  for (Parameter p : kParameters)
    if (has_parameter(kind, p)) out.push_back(p);
  return out;
}

ordered_json row_of(const Sweep& s, std::size_t index, const PointOutcome& outcome,
                    const Provenance& provenance) {
  ordered_json row;
  row["index"] = index;
  const auto at = s.coordinates(index);
  for (std::size_t a = 0; a < s.axes.size(); ++a) row[s.axes[a].path] = s.axes[a].values[at[a]];
  row["status"] = kPointStatuses[outcome.summary ? 0 : 1];
  const json summary = outcome.summary ? to_json(*outcome.summary) : json::object();
  for (const auto& c : detail::summary_columns())
    row[c] = summary.contains(c) ? summary[c] : json(nullptr);
  for (Parameter p : swept_sensitivities(s)) {
    json dJ = nullptr;
    if (outcome.summary)
      for (const Sensitivity& x : outcome.summary->sensitivities)
        if (x.parameter == p) dJ = x.dJ;
    row[sensitivity_column(p)] = dJ;
  }
  row["error"] = outcome.summary ? json(nullptr) : json(outcome.error);
  const json p = to_json(provenance);
  for (const auto& c : detail::provenance_columns()) row[c] = p[c];
  return row;
}

// The columns warm starts add to a row, before "error".
std::vector<std::string> warm_columns(const Sweep& s) {
  if (s.warm_start == WarmStart::cold) return {};
  std::vector<std::string> out = {"forward_passes", "backward_passes", "gradient_passes"};
  if (s.warm_start == WarmStart::both) out.insert(out.end(), {"start_won", "start_gap"});
  return out;
}

// `row` with `warm`'s columns set (and absent ones null), placed before "error".
ordered_json with_warm(const Sweep& s, const ordered_json& row, const ordered_json& warm) {
  const auto cols = warm_columns(s);
  if (cols.empty()) return row;
  ordered_json out;
  for (const auto& [key, value] : row.items()) {
    if (key == "error")
      for (const auto& c : cols) out[c] = warm.contains(c) ? warm[c] : ordered_json();
    out[key] = value;
  }
  return out;
}

// One solve of a point's spec, as solve_point makes it.
struct PointSolve {
  ProblemSpec spec;
  Provenance provenance;
  SolveResult result;
  bool discarded = false;
};

PointSolve solve_spec(ProblemSpec spec, const SolveHooks& hooks, unsigned max_threads,
                      const std::function<bool()>& timed_out) {
  PointSolve out;
  // The provenance names the spec as submitted: the thread count below is
  // the node's, not the point's, and leaves every result digit unchanged.
  out.provenance = provenance(spec);
  if (!spec.solver.starts.empty())
    spec.solver.threads = static_cast<int>(solve_threads(spec.solver, max_threads));
  SolveHooks h = hooks;
  if (hooks.discard_stopped)
    h.discard_stopped = [&] { return out.discarded = hooks.discard_stopped(); };
  out.result = solve(spec, h);
  if (out.result.status == SolveStatus::cancelled && timed_out && timed_out())
    mark_time_limit(spec.solver, out.result);
  out.spec = std::move(spec);
  return out;
}

}  // namespace

SolvedPoint solve_point(const Sweep& sweep, std::size_t index, const SolveHooks& hooks,
                        unsigned max_threads, const std::function<bool()>& timed_out,
                        const std::optional<InitialGuess>& start) {
  const bool continued = sweep.warm_start != WarmStart::cold;
  SolvedPoint out;
  if (continued) out.start = start;
  // continuation: the continued solve only; both: the cold one too, unless
  // the point heads its chain (then both start from the base's: one solve).
  std::optional<PointSolve> cold, warm;
  if (sweep.warm_start != WarmStart::continuation || !start) {
    cold = solve_spec(parse_problem(sweep.point_spec(index)), hooks, max_threads, timed_out);
    if (cold->discarded) return {};
  }
  if (continued && start) {
    warm = solve_spec(point_problem(sweep, index, start), hooks, max_threads, timed_out);
    if (warm->discarded) return {};
  }
  const PointSolve& chain = warm ? *warm : *cold;  // what the chain goes on from
  const PointSolve* kept = &chain;
  ordered_json extra;
  if (continued) {
    SolveStats passes = chain.result.stats;
    if (cold && warm) {
      passes.forward_passes += cold->result.stats.forward_passes;
      passes.backward_passes += cold->result.stats.backward_passes;
      passes.gradient_passes += cold->result.stats.gradient_passes;
    }
    extra["forward_passes"] = passes.forward_passes;
    extra["backward_passes"] = passes.backward_passes;
    extra["gradient_passes"] = passes.gradient_passes;
  }
  if (sweep.warm_start == WarmStart::both) {
    // The larger J is kept; a tie keeps the cold start, as a multi-start
    // keeps its first. A start that broke down loses to one that did not.
    const PointSolve& c = *cold;
    const PointSolve& w = warm ? *warm : *cold;
    const bool c_ok = c.result.has_solution(), w_ok = w.result.has_solution();
    const bool warm_won = warm && w_ok && (!c_ok || w.result.J > c.result.J);
    kept = warm_won ? &w : &c;
    extra["start_won"] = warm_won ? "continuation" : "cold";
    extra["start_gap"] = c_ok && w_ok ? json(std::abs(w.result.J - c.result.J)) : json(nullptr);
  }
  if (continued && chain.result.has_solution() && index + 1 < sweep.points() &&
      (index + 1) % sweep.chain_length() != 0)
    out.next = next_start(parse_problem(sweep.point_spec(index + 1)), chain.result);
  PointOutcome outcome;
  const SolveResult& r = kept->result;
  if (r.has_solution()) {
    outcome.summary = summarise(kept->spec, r);
    if (sweep.keep == SweepKeep::full) out.result = to_json(r, kept->provenance);
  } else {
    outcome.error = "numerical breakdown: " + r.breakdown;
  }
  out.row = with_warm(sweep, row_of(sweep, index, outcome, kept->provenance), extra);
  return out;
}

InitialGuess next_start(const ProblemSpec& next, const SolveResult& solved) {
  const Bound b = control_bound(next.problem, next.u_max);
  InitialGuess g;
  g.kind = GuessKind::values;
  g.values = solved.u;
  for (double& v : g.values) v = std::clamp(v, b.min, b.max);
  // Under a floor, the augmented Lagrangian goes on from where its
  // predecessor's ended: its multipliers and its penalty.
  if (next.constraints && !next.constraints->n_min_max && solved.constraints &&
      solved.constraints->multipliers.size() == 2 * solved.u.size() + 1 &&
      solved.constraints->penalty > 0) {
    g.multipliers = solved.constraints->multipliers;
    g.penalty = solved.constraints->penalty;
  }
  return g;
}

ProblemSpec point_problem(const Sweep& sweep, std::size_t index,
                          const std::optional<InitialGuess>& start, bool cold_won) {
  ProblemSpec spec = parse_problem(sweep.point_spec(index));
  if (sweep.warm_start != WarmStart::cold && start && !cold_won) spec.solver.initial_guess = *start;
  return spec;
}

json to_json(const InitialGuess& g) { return detail::guess_json(g); }

InitialGuess start_from_json(const json& j) {
  InitialGuess g;
  g.kind = GuessKind::values;
  g.values = j.at("values").get<std::vector<double>>();
  if (j.contains("multipliers")) g.multipliers = j["multipliers"].get<std::vector<double>>();
  if (j.contains("penalty")) g.penalty = j["penalty"].get<double>();
  return g;
}

std::vector<std::string> point_columns(const Sweep& s) {
  std::vector<std::string> cols = {"index"};
  for (const auto& a : s.axes) cols.push_back(a.path);
  cols.push_back("status");
  for (const auto& c : detail::summary_columns()) cols.push_back(c);
  for (Parameter p : swept_sensitivities(s)) cols.push_back(sensitivity_column(p));
  for (const auto& c : warm_columns(s)) cols.push_back(c);
  cols.push_back("error");
  for (const auto& c : detail::provenance_columns()) cols.push_back(c);
  return cols;
}

ordered_json point_row(const Sweep& s, std::size_t index, const PointOutcome& outcome) {
  return with_warm(s, row_of(s, index, outcome, provenance(parse_problem(s.point_spec(index)))),
                   ordered_json::object());
}

ordered_json point_table(const std::vector<std::string>& columns,
                         const std::vector<ordered_json>& rows) {
  ordered_json cols = ordered_json::object();
  for (const auto& c : columns) cols[c] = ordered_json::array();
  for (const auto& row : rows)
    for (const auto& c : columns) cols[c].push_back(row.contains(c) ? row[c] : ordered_json());
  return {{"columns", std::move(cols)}};
}

std::string csv_cell(const ordered_json& v) {
  if (v.is_null()) return "";
  std::string text = v.is_string() ? v.get<std::string>() : v.dump();
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
  return quoted + "\"";
}

std::string csv_header(const std::vector<std::string>& columns) {
  std::vector<std::string> cells;
  for (const auto& c : columns) cells.push_back(csv_cell(c));
  return csv_line(cells);
}

std::string csv_row(const ordered_json& row, const std::vector<std::string>& columns) {
  std::vector<std::string> cells;
  for (const auto& c : columns)
    cells.push_back(csv_cell(row.contains(c) ? row[c] : ordered_json()));
  return csv_line(cells);
}

std::string csv_line(const std::vector<std::string>& cells) {
  std::string line;
  for (std::size_t i = 0; i < cells.size(); ++i) line += (i ? "," : "") + cells[i];
  return line + "\r\n";
}

namespace detail {

void add_sweep_schemas(json& defs) {
  const json pointer = {{"type", "string"},
                        {"pattern", "^(/([^/~]|~[01])*)+$"},
                        {"description",
                         "A JSON pointer (RFC 6901) to a field of the base spec, "
                         "with its defaults filled in: /objective/C2, /game/A0/0, "
                         "/solver/initial_guess."},
                        {"examples", {"/game/theta"}}};
  auto range = [](bool log) {
    json end = {{"type", "number"}};
    if (log) end["exclusiveMinimum"] = 0;
    json from = end, to = end;
    from["description"] = "The first value.";
    to["description"] = "The last value.";
    return json{{"type", "array"},
                {"prefixItems",
                 {from,
                  to,
                  {{"type", "integer"},
                   {"minimum", 1},
                   {"maximum", kMaxSweepPoints},
                   {"description", "How many values, both ends included (1 needs from = to)."}}}},
                // Three members and no more: maxItems rather than items false,
                // which OpenAPI linters read as an array without items.
                {"items", {{"type", "number"}}},
                {"minItems", 3},
                {"maxItems", 3},
                {"description",
                 log ? "[from, to, count], spaced geometrically (from, to > 0), rounded to 15 "
                       "significant digits."
                     : "[from, to, count], spaced evenly, rounded to 15 significant digits."}};
  };
  json axes = json::array();
  for (AxisSpacing spacing : kAxisSpacings) {
    const char* key = name(spacing);
    json values = spacing == AxisSpacing::values
                      ? json{{"type", "array"},
                             {"items", {{"description", "A value of the field at path."}}},
                             {"minItems", 1},
                             {"maxItems", kMaxSweepPoints},
                             {"description",
                              "The axis's values, each set at path as it is (a number, an initial "
                              "guess, an array of payoffs, ...)."}}
                      : range(spacing == AxisSpacing::log);
    axes.push_back({{"type", "object"},
                    {"title", std::string(key) + " axis"},
                    {"properties", {{"path", pointer}, {key, values}}},
                    {"required", {"path", key}},
                    {"additionalProperties", false}});
  }
  defs["SweepAxis"] = {{"description",
                        "One axis: a field of the spec and its values, given as "
                        "exactly one of values, linspace, logspace."},
                       {"oneOf", axes}};
  defs["SweepDocument"] = {
      {"type", "object"},
      {"description",
       "A parameter sweep: a base spec and axes of values at fields of it, at most 100000 points; "
       "every point's spec must be valid. Written back with the base's defaults filled in."},
      {"properties",
       {{"base",
         {{"$ref", "#/$defs/ProblemRequest"},
          {"description", "The spec every point starts from: a problem spec or a solve preset."}}},
        {"axes",
         {{"type", "array"},
          {"minItems", 1},
          {"items", ref("SweepAxis")},
          {"description", "The axes; no two may name the same field or one inside another."}}},
        {"mode",
         {{"enum", names_of(kSweepModes)},
          {"default", name(SweepMode::grid)},
          {"description",
           "grid: every combination, the first axis varying slowest; zip: the "
           "axes' values taken together (all of one length)."}}},
        {"keep",
         {{"enum", names_of(kSweepKeeps)},
          {"default", name(SweepKeep::summary)},
          {"description", "summary: each point's row; full: also its whole result."}}},
        {"warm_start",
         {{"enum", names_of(kWarmStarts)},
          {"default", name(WarmStart::cold)},
          {"description",
           "cold: every point from the base's solver.initial_guess. continuation: the points "
           "of each chain (a run of the last axis's values, the others fixed; zip: the whole "
           "sweep) in order, each from its predecessor's solved control clipped into its "
           "control set, the first from the base's start; every point on one grid, no axis "
           "on the start, no multi-start. both: each point solved cold and continued, keeping "
           "the larger J (start_won, start_gap)."}}}}},
      {"required", {"base", "axes"}},
      {"additionalProperties", false}};

  // A row: a succeeded point's summary, or a failed point's error.
  const json summary = summary_schema(false);
  const json provenance = provenance_schema();
  json variants = json::array();
  json columns = json::object();
  for (const char* status : kPointStatuses) {
    const bool ok = std::string(status) == kPointStatuses[0];
    json row = {
        {"type", "object"},
        {"title", std::string(status) + " point"},
        {"properties",
         {{"index", {{"type", "integer"}, {"minimum", 0}, {"description", "The point's index."}}},
          {"status", {{"const", status}, {"description", "Whether it has a summary."}}}}},
        {"patternProperties",
         {{"^/", {{"description", "Each axis's value at this point, by its path."}}},
          {"^dJ:/",
           {{"type", ok ? json{"number", "null"} : json("null")},
            {"description",
             "With solver.sensitivities: dJ/dp for the parameter at that pointer (the "
             "result's sensitivities[pointer].dJ); null where the point has none."}}}}},
        {"additionalProperties", false}};
    json required = {"index", "status"};
    for (const auto& [key, s] : summary["properties"].items()) {
      row["properties"][key] = ok ? s : json{{"type", "null"}, {"description", s["description"]}};
      const auto& needed = summary["required"];
      if (std::find(needed.begin(), needed.end(), key) != needed.end()) required.push_back(key);
    }
    const json count = {{"type", "integer"}, {"minimum", 0}};
    for (const char* key : {"forward_passes", "backward_passes", "gradient_passes"})
      row["properties"][key] = {
          {"anyOf", {count, {{"type", "null"}}}},
          {"description",
           "warm_start continuation or both: the point's passes (SolveStats; for both, its "
           "two solves'); null for a point that was not solved."}};
    row["properties"]["start_won"] = {
        {"enum", {"cold", "continuation", nullptr}},
        {"description",
         "warm_start both: whose J the row keeps (a tie keeps cold; a chain's first point "
         "has one start: cold)."}};
    row["properties"]["start_gap"] = {
        {"type", {"number", "null"}},
        {"minimum", 0},
        {"description",
         "warm_start both: |J(continued) - J(cold)|; null where either broke down."}};
    row["properties"]["error"] =
        ok ? json{{"type", "null"}}
           : json{{"type", "string"}, {"description", "Why the point has no summary."}};
    required.push_back("error");
    // Not required: the rows an earlier release stored have no provenance,
    // and are served as they were stored.
    for (const auto& [key, s] : provenance["properties"].items()) row["properties"][key] = s;
    if (ok)
      row["properties"]["result"] = {
          {"$ref", "#/$defs/SolveResult"},
          {"description", "keep full: the point's whole result (otoc sweep's JSON lines)."}};
    row["required"] = required;
    for (const auto& [key, s] : row["properties"].items()) {
      if (key == "result") continue;
      columns[key]["type"] = "array";
      columns[key]["items"]["anyOf"].push_back(s);
    }
    variants.push_back(std::move(row));
  }
  defs["SweepRow"] = {{"description",
                       "A point of a sweep: its index, its axis values, and its "
                       "summary or its error, with its provenance."},
                      {"oneOf", variants}};
  defs["SweepTable"] = {
      {"type", "object"},
      {"description", "A sweep's rows as columns: each column's values in index order."},
      {"properties",
       {{"columns",
         {{"type", "object"},
          {"properties", columns},
          {"patternProperties",
           {{"^/",
             {{"type", "array"},
              {"items", {{"description", "The axis's value at each point."}}},
              {"description", "An axis's values, by its path."}}},
            {"^dJ:/",
             {{"type", "array"},
              {"items", {{"type", {"number", "null"}}}},
              {"description", "A sensitivity's dJ at each point (null where it has none)."}}}}},
          {"additionalProperties", false}}}}},
      {"required", {"columns"}},
      {"additionalProperties", false}};
  defs["SweepCsv"] = {
      {"type", "string"},
      {"description",
       "text/csv (RFC 4180, CRLF line ends): a header of the columns, then one line per point. "
       "The columns: index, each axis's path, status, the summary's, with solver.sensitivities "
       "a dJ:POINTER per parameter, with warm_start continuation forward_passes, "
       "backward_passes, gradient_passes (both: and start_won, start_gap), error, the "
       "provenance's. A "
       "null is an empty cell, a string is written as it is (quoted when it holds a comma, a "
       "quote or a line end), any other value as its JSON."}};
}

}  // namespace detail

}  // namespace otoc::codec
