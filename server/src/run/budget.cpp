#include "budget.hpp"

#include <algorithm>
#include <cstdio>
#include <string>
#include <thread>

#include "otoc/cost.hpp"

namespace otoc::server {

namespace {

std::string mb(double bytes) {
  char text[32];
  std::snprintf(text, sizeof text, "%.0f MB", bytes / 1e6);
  return text;
}

// The fields a job's work and memory grow with, each given the same text.
void add_all(std::vector<FieldError>& errors, const std::vector<const char*>& pointers,
             const std::string& text) {
  for (const char* p : pointers) errors.push_back({p, text});
}

// Where a point's error is shown: at the axis values that set the fields
// named (an axis of /solver/dt, say), else at the axes.
void blame(const codec::Sweep& sweep, std::size_t index, const std::vector<FieldError>& over,
           std::vector<FieldError>& errors) {
  std::vector<FieldError> at_axis, at_axes;
  for (const FieldError& f : over) {
    FieldError b = codec::blame_point(sweep, index, f);
    (b.pointer == "/axes" ? at_axes : at_axis).push_back(std::move(b));
  }
  for (FieldError& b : at_axis.empty() ? at_axes : at_axis) {
    const bool seen = std::any_of(errors.begin(), errors.end(),
                                  [&](const FieldError& e) { return e.pointer == b.pointer; });
    if (!seen) errors.push_back(std::move(b));
  }
}

}  // namespace

unsigned thread_share(int workers) {
  const unsigned hardware = std::max(1u, std::thread::hardware_concurrency());
  return std::max(1u, hardware / static_cast<unsigned>(std::max(workers, 1)));
}

std::vector<FieldError> over_budget(const ProblemSpec& spec, const Budget& b) {
  const SolveCost cost = estimate_cost(spec, b.solve_threads);
  std::vector<FieldError> errors;
  const long N = grid_intervals(spec.horizon, spec.solver.dt);
  const std::size_t starts = std::max<std::size_t>(spec.solver.starts.size(), 1);
  if (b.max_work > 0 && cost.work > b.max_work) {
    char text[400];
    if (spec.solver.starts.empty())
      std::snprintf(text, sizeof text,
                    "the job's estimated work, grid intervals x (iterations + 1) = %ld x %d = "
                    "%.0f, exceeds this server's limit of %g (--max-work): lower "
                    "solver.iterations, or horizon / solver.dt",
                    N, spec.solver.iterations + 1, cost.work, b.max_work);
    else
      std::snprintf(text, sizeof text,
                    "the job's estimated work, grid intervals x (iterations + 1) x starts = %ld "
                    "x %d x %zu = %.0f, exceeds this server's limit of %g (--max-work): lower "
                    "solver.iterations, solver.starts, or horizon / solver.dt",
                    N, spec.solver.iterations + 1, starts, cost.work, b.max_work);
    add_all(errors, {"/solver/iterations", "/solver/dt"}, text);
    if (!spec.solver.starts.empty()) errors.push_back({"/solver/starts", text});
  }
  if (b.max_request_memory > 0 && cost.peak_bytes > b.max_request_memory) {
    const std::string text =
        "the solve's estimated peak memory, " + mb(cost.peak_bytes) + " (" + std::to_string(N) +
        " grid intervals, " + std::to_string(cost.threads) + " start(s) at once" +
        (spec.solver.method == SolverMethod::lbfgsb
             ? ", lbfgsb memory " + std::to_string(spec.solver.lbfgsb.memory)
             : std::string()) +
        "), exceeds this server's limit of " + mb(b.max_request_memory) +
        " (--max-request-memory): raise solver.dt or lower horizon" +
        (spec.solver.method == SolverMethod::lbfgsb ? ", solver.lbfgsb.memory" : "") +
        (spec.solver.starts.empty() ? "" : " or solver.threads");
    add_all(errors, {"/solver/dt", "/horizon"}, text);
    if (spec.solver.method == SolverMethod::lbfgsb)
      errors.push_back({"/solver/lbfgsb/memory", text});
    if (cost.threads > 1) errors.push_back({"/solver/threads", text});
  }
  return errors;
}

std::vector<FieldError> over_budget(const codec::Sweep& sweep, const Budget& b) {
  std::vector<FieldError> errors;
  const codec::SweepCost& c = sweep.cost;
  // One point is a job: its work and its memory bounded as a job's are.
  Budget point = b;
  point.max_work = b.max_work > 0 && c.point_work > b.max_work ? b.max_work : 0;
  point.max_request_memory =
      b.max_request_memory > 0 && c.point_bytes > b.max_request_memory ? b.max_request_memory : 0;
  // Within budget (the sweep's cost says so) nothing is parsed again; over
  // it, each point over is named, as a job's fields are, up to 20.
  constexpr std::size_t kMaxErrors = 20;
  if (point.max_work > 0 || point.max_request_memory > 0) {
    const Budget per_point{point.max_work, 0, 0, b.solve_threads, b.hold_memory};
    for (std::size_t i = 0; i < sweep.points() && errors.size() < kMaxErrors; ++i) {
      const ProblemSpec spec = codec::parse_problem(sweep.point_spec(i));
      if (point.max_work > 0) blame(sweep, i, over_budget(spec, per_point), errors);
      if (point.max_request_memory > 0) {
        const bool full = sweep.keep == codec::SweepKeep::full;
        const double bytes =
            codec::point_peak_bytes(sweep.keep, estimate_cost(spec, b.solve_threads));
        if (bytes <= b.max_request_memory) continue;
        const std::string text = "point " + std::to_string(i) + "'s estimated peak memory, " +
                                 mb(bytes) + (full ? " with its whole result written out" : "") +
                                 ", exceeds this server's limit of " + mb(b.max_request_memory) +
                                 " (--max-request-memory): raise solver.dt, lower horizon" +
                                 (full ? ", or keep \"summary\"" : "");
        blame(sweep, i, {{"/solver/dt", text}, {"/horizon", text}}, errors);
      }
    }
  }
  if (b.max_keep_bytes > 0 && c.keep_bytes > b.max_keep_bytes) {
    const std::string text = "keep \"full\" would store up to " + mb(c.keep_bytes) + " (" +
                             std::to_string(sweep.points()) +
                             " points' whole results), over this server's limit of " +
                             mb(b.max_keep_bytes) +
                             " per sweep (--max-keep-bytes): keep \"summary\", fewer points, "
                             "or a coarser solver.dt";
    errors.push_back({"/keep", text});
  }
  return errors;
}

}  // namespace otoc::server
