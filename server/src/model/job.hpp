// The job model: a job's status, the summary of its solve and the reason it
// failed, each a type with one JSON form, and the durable record the store
// keeps. Everything else in the service speaks these types, never strings.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "otoc/result.hpp"
#include "otoc/spec.hpp"
#include "otoc/summary.hpp"
#include "otoc/validate.hpp"

namespace otoc::server {

// The one text form of the service's JSON: compact, keys as the value has
// them, invalid UTF-8 replaced (a label is the client's text).
std::string dump(const nlohmann::json&);

enum class JobStatus { queued, running, succeeded, failed, cancelled };
inline constexpr std::array kJobStatuses = {JobStatus::queued, JobStatus::running,
                                            JobStatus::succeeded, JobStatus::failed,
                                            JobStatus::cancelled};
const char* name(JobStatus);
std::optional<JobStatus> parse_job_status(std::string_view);
std::string job_status_names();  // "queued, running, ...", for messages
inline bool is_finished(JobStatus s) {
  return s == JobStatus::succeeded || s == JobStatus::failed || s == JobStatus::cancelled;
}

// What a job's solve came to, its quick look at the result: the core's
// summary of one solve (what a sweep keeps per point) and what a job adds.
// A job has one when its solve has a solution (succeeded, or cancelled with
// its best control so far).
struct JobSummary {
  SolveSummary solve;
  Coordinates coordinates = Coordinates::plain;  // what was integrated: plain or logit
  int iterations = 0;                            // K requested (solver.iterations)
  std::string breakdown;  // solve.solver_status == breakdown: what broke down
  // False for a summary of a job solved by otoc 0.1.0 before it kept
  // gradient_norm: solve.gradient_norm is then meaningless and is written
  // as null, never as a number made up for it.
  bool gradient_norm_known = true;
  // The members a summary stored by an earlier release lacks (n_lowest,
  // n_mean): left out when it is written again, not made up.
  std::vector<std::string> absent;

  // Needs r.has_solution().
  static JobSummary of(const ProblemSpec&, const SolveResult&);
  // The last iterate, as a finished job's progress shows it.
  IterationRecord last_iterate() const {
    return {solve.iterations_done, solve.J, solve.theta, std::nullopt, 0};
  }
  bool operator==(const JobSummary&) const;
};

// The verdict on a result read back from the store: the core's
// judge_convergence(), unless the result was stored without its
// gradient_norm (by otoc 0.1.0, before it kept one) and the verdict or its
// reason would rest on that number (lbfgsb's verdict; a cancelled solve's
// reason quotes it): then undetermined, saying why, rather than judged on a
// made-up value.
ConvergenceVerdict judge_stored(const SolverOptions&, const SolveResult&, bool gradient_norm_known);

// Why a job failed. `breakdown` is a numerical breakdown at u_0 (no iterate
// to report); `invalid_spec` a spec the solver refused; `invalid_stored_spec`
// a stored spec this version cannot parse; `timeout` a solve stopped at the
// server's --job-timeout (it keeps its best control so far: a summary and a
// result); `solver_error` anything else; `lost` a job whose server stopped
// (killed, crashed, restarted; on PostgreSQL, its node's lease expired) on
// each of --max-attempts runs.
enum class JobErrorType {
  invalid_spec,
  breakdown,
  invalid_stored_spec,
  timeout,
  solver_error,
  lost
};
const char* name(JobErrorType);

struct JobError {
  JobErrorType type = JobErrorType::solver_error;
  std::string detail;
  std::vector<FieldError> errors;  // invalid_spec: every bad field
  bool operator==(const JobError&) const;
};

// What a user says about a job (PATCH /jobs/{id}): a name, notes and tags,
// kept with the job and searched by GET /jobs. Empty: not given.
struct JobAnnotation {
  std::string name, notes;
  std::vector<std::string> tags;  // in the order given, each once
  bool empty() const { return name.empty() && notes.empty() && tags.empty(); }
  bool operator==(const JobAnnotation&) const = default;
};

// The durable part of a job: what the store keeps and loads back.
struct JobRecord {
  std::string id;
  JobStatus status = JobStatus::queued;
  ProblemKind problem = ProblemKind::incentive;
  std::string request;          // the submitted body, canonical JSON (idempotency check)
  std::string spec;             // the parsed spec with defaults filled in (what is solved)
  std::string idempotency_key;  // empty = none
  std::int64_t created_ms = 0, started_ms = 0, finished_ms = 0;  // 0 = not yet
  std::optional<JobSummary> summary;
  std::optional<JobError> error;  // failed jobs
  int attempts = 0;               // times a worker started it (a server restart makes it > 1)
  int restarts = 0;  // finished jobs: restarts of the last attempt's solve (auto -> logit)
  // estimated_work() of the spec, stored with a submission to PostgreSQL so
  // that an express worker's claim can pick short jobs; 0 = not known.
  double work = 0;
  JobAnnotation annotation;  // written by PATCH only, never by a run
};

// The durable part of a sweep: its document once, canonical (axes as values),
// and nothing per point until the point has finished.
struct SweepRecord {
  std::string id;
  JobStatus status = JobStatus::queued;  // a sweep's status has the job's five names
  std::string request;                   // the submitted body, canonical (idempotency check)
  std::string document;                  // codec::to_json(Sweep): what is expanded
  std::string idempotency_key;           // empty = none
  std::int64_t created_ms = 0, started_ms = 0, finished_ms = 0;  // 0 = not yet
  std::size_t points = 0;
};

// A finished point: succeeded or failed, and its table row (codec::point_row).
struct PointRecord {
  std::size_t index = 0;
  JobStatus status = JobStatus::succeeded;
  std::string row;
};

// By the one name() of each enum.
std::optional<ProblemKind> parse_problem_kind(std::string_view);
std::optional<SolveStatus> parse_solve_status(std::string_view);
std::optional<Coordinates> parse_coordinates(std::string_view);
std::optional<Convergence> parse_convergence(std::string_view);
std::optional<SolverMethod> parse_solver_method(std::string_view);

// One JSON form each. The parsers take what to_json writes and throw
// std::invalid_argument naming the member that is missing or wrong.
nlohmann::json to_json(const JobSummary&);
nlohmann::json to_json(const JobError&);
JobSummary summary_from_json(const nlohmann::json&);
JobError error_from_json(const nlohmann::json&);
// {"name", "notes", "tags"}, members left out when empty; the store keeps
// this text (none for an empty annotation).
nlohmann::json to_json(const JobAnnotation&);
JobAnnotation annotation_from_json(const nlohmann::json&);

}  // namespace otoc::server
