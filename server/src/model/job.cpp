#include "job.hpp"

#include <stdexcept>

#include "otoc/codec/codec.hpp"
#include "otoc/codec/sweep.hpp"

namespace otoc::server {

std::string dump(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

using nlohmann::json;

namespace {

// Parsing goes through the one name() of each enum: these lists only say
// which values exist (the solver's own, kSolveStatuses and kConvergences, are
// the core's).
constexpr std::array kCoordinates = {Coordinates::automatic, Coordinates::plain,
                                     Coordinates::logit};
constexpr std::array kProblems = {ProblemKind::incentive, ProblemKind::propaganda,
                                  ProblemKind::awareness};
constexpr std::array kMethods = {SolverMethod::hill_climb, SolverMethod::lbfgsb};
constexpr std::array kErrorTypes = {JobErrorType::invalid_spec,        JobErrorType::breakdown,
                                    JobErrorType::invalid_stored_spec, JobErrorType::timeout,
                                    JobErrorType::solver_error,        JobErrorType::lost};

template <typename Values>
auto by_name(const Values& values, std::string_view text)
    -> std::optional<std::decay_t<decltype(*std::begin(values))>> {
  for (auto v : values)
    if (text == name(v)) return v;
  return std::nullopt;
}

[[noreturn]] void bad_member(const char* key, const char* expected) {
  throw std::invalid_argument(std::string("member \"") + key + "\" must be " + expected);
}

const json& member(const json& j, const char* key) {
  if (!j.is_object()) throw std::invalid_argument("expected an object");
  auto it = j.find(key);
  if (it == j.end()) throw std::invalid_argument(std::string("member \"") + key + "\" is missing");
  return *it;
}

double number(const json& j, const char* key) {
  const json& v = member(j, key);
  if (!v.is_number()) bad_member(key, "a number");
  return v.get<double>();
}

int integer(const json& j, const char* key) {
  const json& v = member(j, key);
  if (!v.is_number_integer()) bad_member(key, "an integer");
  return v.get<int>();
}

std::string text(const json& j, const char* key) {
  const json& v = member(j, key);
  if (!v.is_string()) bad_member(key, "a string");
  return v.get<std::string>();
}

template <typename Values>
auto choice(const json& j, const char* key, const Values& values) {
  auto v = by_name(values, text(j, key));
  if (!v) bad_member(key, "a known name");
  return *v;
}

}  // namespace

const char* name(JobStatus s) {
  switch (s) {
    case JobStatus::queued: return "queued";
    case JobStatus::running: return "running";
    case JobStatus::succeeded: return "succeeded";
    case JobStatus::failed: return "failed";
    case JobStatus::cancelled: return "cancelled";
  }
  return "?";
}

std::optional<JobStatus> parse_job_status(std::string_view text) {
  return by_name(kJobStatuses, text);
}

std::string job_status_names() {
  std::string out;
  for (JobStatus s : kJobStatuses) out += (out.empty() ? "" : ", ") + std::string(name(s));
  return out;
}

const char* name(JobErrorType t) {
  switch (t) {
    case JobErrorType::invalid_spec: return "invalid-spec";
    case JobErrorType::breakdown: return "breakdown";
    case JobErrorType::invalid_stored_spec: return "invalid-stored-spec";
    case JobErrorType::timeout: return "timeout";
    case JobErrorType::solver_error: return "solver-error";
    case JobErrorType::lost: return "lost";
  }
  return "?";
}

std::optional<ProblemKind> parse_problem_kind(std::string_view text) {
  return by_name(kProblems, text);
}

std::optional<SolveStatus> parse_solve_status(std::string_view text) {
  return by_name(kSolveStatuses, text);
}

std::optional<Convergence> parse_convergence(std::string_view text) {
  return by_name(kConvergences, text);
}

std::optional<SolverMethod> parse_solver_method(std::string_view text) {
  return by_name(kMethods, text);
}

std::optional<Coordinates> parse_coordinates(std::string_view text) {
  return by_name(kCoordinates, text);
}

JobSummary JobSummary::of(const ProblemSpec& spec, const SolveResult& r) {
  JobSummary s;
  s.solve = summarise(spec, r);
  s.coordinates = r.coordinates;
  s.iterations = spec.solver.iterations;
  if (r.status == SolveStatus::breakdown) s.breakdown = r.breakdown;
  return s;
}

ConvergenceVerdict judge_stored(const SolverOptions& solver, const SolveResult& r,
                                bool gradient_norm_known) {
  if (gradient_norm_known || !r.has_solution() ||
      (solver.method != SolverMethod::lbfgsb && r.status != SolveStatus::cancelled &&
       r.status != SolveStatus::time_limit))
    return judge_convergence(solver, r);
  return {Convergence::undetermined,
          "Undetermined: this result was stored by otoc 0.1.0 without its gradient_norm, " +
              std::string(solver.method == SolverMethod::lbfgsb
                              ? "on which lbfgsb's verdict rests"
                              : "and the solve was stopped before its own stopping test") +
              "; nothing is claimed."};
}

// Equal when they read the same: every member the summary is written with.
bool JobSummary::operator==(const JobSummary& o) const { return to_json(*this) == to_json(o); }

bool JobError::operator==(const JobError& o) const {
  if (type != o.type || detail != o.detail || errors.size() != o.errors.size()) return false;
  for (std::size_t i = 0; i < errors.size(); ++i)
    if (errors[i].pointer != o.errors[i].pointer || errors[i].message != o.errors[i].message)
      return false;
  return true;
}

json to_json(const JobSummary& s) {
  json j = codec::to_json(s.solve);
  j["coordinates"] = name(s.coordinates);
  j["iterations"] = s.iterations;
  if (!s.gradient_norm_known) j["gradient_norm"] = nullptr;
  if (s.solve.solver_status == SolveStatus::breakdown) j["breakdown"] = s.breakdown;
  for (const std::string& key : s.absent) j.erase(key);
  return j;
}

JobSummary summary_from_json(const json& j) {
  JobSummary s;
  SolveSummary& v = s.solve;
  v.J = number(j, "J");
  v.theta = number(j, "theta");
  // Absent from summaries otoc 0.1.0 stored before it kept gradient_norm,
  // null once such a summary was read and written again: not known.
  s.gradient_norm_known = j.contains("gradient_norm") && !j["gradient_norm"].is_null();
  if (s.gradient_norm_known) v.gradient_norm = number(j, "gradient_norm");
  v.solver_status = choice(j, "solver_status", kSolveStatuses);
  // Summaries stored before the core judged convergence have none to show.
  if (j.contains("convergence")) v.convergence = choice(j, "convergence", kConvergences);
  v.iterations_done = integer(j, "iterations_done");
  v.solve_ms = number(j, "solve_ms");
  v.x_T = number(j, "x_T");
  v.n_T = number(j, "n_T");
  if (!member(j, "o_T").is_null()) v.o_T = number(j, "o_T");
  v.mean_abs_u = number(j, "mean_abs_u");
  v.max_abs_u = number(j, "max_abs_u");
  if (!member(j, "switches").is_null()) v.switches = integer(j, "switches");
  for (auto [key, out] : {std::pair{"n_lowest", &v.n_lowest}, {"n_mean", &v.n_mean}}) {
    if (j.contains(key))
      *out = number(j, key);
    else
      s.absent.emplace_back(key);
  }
  for (auto [key, out] : {std::pair{"time_below_floor", &v.time_below_floor},
                          {"max_violation", &v.max_violation},
                          {"price", &v.price}})
    if (j.contains(key) && !j[key].is_null()) *out = number(j, key);
  v.regime = text(j, "regime");
  s.coordinates = choice(j, "coordinates", kCoordinates);
  s.iterations = integer(j, "iterations");
  const json& warnings = member(j, "warnings");
  if (!warnings.is_array()) bad_member("warnings", "an array of strings");
  for (const auto& w : warnings) {
    if (!w.is_string()) bad_member("warnings", "an array of strings");
    v.warnings.push_back(w.get<std::string>());
  }
  if (v.solver_status == SolveStatus::breakdown && j.contains("breakdown"))
    s.breakdown = text(j, "breakdown");
  return s;
}

json to_json(const JobError& e) {
  json j = {{"type", name(e.type)}, {"detail", e.detail}};
  if (!e.errors.empty()) j["errors"] = codec::to_json(e.errors);
  return j;
}

JobError error_from_json(const json& j) {
  JobError e;
  e.type = choice(j, "type", kErrorTypes);
  e.detail = text(j, "detail");
  if (j.contains("errors")) {
    const json& errors = j["errors"];
    if (!errors.is_array()) bad_member("errors", "an array of {pointer, message}");
    for (const auto& fe : errors) e.errors.push_back({text(fe, "pointer"), text(fe, "message")});
  }
  return e;
}

json to_json(const JobAnnotation& a) {
  json j = json::object();
  if (!a.name.empty()) j["name"] = a.name;
  if (!a.notes.empty()) j["notes"] = a.notes;
  if (!a.tags.empty()) j["tags"] = a.tags;
  return j;
}

JobAnnotation annotation_from_json(const json& j) {
  JobAnnotation a;
  if (!j.is_object()) throw std::invalid_argument("expected an object");
  if (j.contains("name")) a.name = text(j, "name");
  if (j.contains("notes")) a.notes = text(j, "notes");
  if (j.contains("tags")) {
    const json& tags = j["tags"];
    if (!tags.is_array()) bad_member("tags", "an array of strings");
    for (const auto& t : tags) {
      if (!t.is_string()) bad_member("tags", "an array of strings");
      a.tags.push_back(t.get<std::string>());
    }
  }
  return a;
}

}  // namespace otoc::server
