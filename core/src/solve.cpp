#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <limits>
#include <mutex>
#include <optional>
#include <system_error>
#include <thread>

#include "exact_gradient.hpp"
#include "floor.hpp"
#include "hill_climb.hpp"
#include "lbfgsb.hpp"
#include "otoc/cost.hpp"
#include "otoc/solver.hpp"
#include "otoc/validate.hpp"
#include "problem_types.hpp"
#include "scalar_pass.hpp"
#include "sensitivities.hpp"
#include "simulate.hpp"

namespace otoc {
namespace detail {
namespace {

// Zeros of the switching function phi on the grid, located by linear
// interpolation between the grid points where its sign flips.
std::vector<double> zero_crossings(const std::vector<double>& phi, double dt) {
  std::vector<double> times;
  for (std::size_t i = 1; i < phi.size(); ++i) {
    const double a = phi[i - 1], b = phi[i];
    if ((a < 0 && b >= 0) || (a >= 0 && b < 0))
      times.push_back((static_cast<double>(i - 1) + a / (a - b)) * dt);
  }
  return times;
}

// The largest ||df/dy||_inf * dt along the final trajectory, and where: RK4
// is stable only below about 2.8 and accurate only well below 1, so a large
// value means the numbers are not to be trusted at this dt.
struct Stiffness {
  double measure = 0, t = 0;
};
template <class Problem>
Stiffness stiffness(const Passes<Problem>& passes, const std::vector<double>& u) {
  Stiffness s;
  for (long i = 0; i < passes.intervals(); ++i) {
    const auto J = passes.problem().dfdy(passes.state_at(i), u[i]);
    const double m = J.cwiseAbs().rowwise().sum().maxCoeff() * passes.dt();
    if (m > s.measure) s = {m, static_cast<double>(i) * passes.dt()};
  }
  return s;
}

template <class Problem>
void fill_solution(const Passes<Problem>& passes, SolveResult& r) {
  const long N = passes.intervals();
  const double dt = passes.dt();
  const auto points = static_cast<std::size_t>(N + 1);
  constexpr bool opinion = Problem::nx == 3;
  r.trajectory = passes.states();
  r.lambda_x.resize(points), r.lambda_n.resize(points);
  if (opinion) r.lambda_o.resize(points);
  for (long i = 0; i <= N; ++i) {
    const auto& l = passes.costate_at(i);
    r.lambda_x[i] = l[0], r.lambda_n[i] = l[1];
    if constexpr (opinion) r.lambda_o[i] = l[2];
  }
  if constexpr (Problem::nx == 2) {
    r.switching_function.resize(points);
    for (long i = 0; i <= N; ++i)
      r.switching_function[i] =
          passes.problem().switching_function(passes.state_at(i), passes.costate_at(i));
    if (passes.problem().C2 == 0) r.switching_times = zero_crossings(r.switching_function, dt);
  }
}

// Near 1 a plain-coordinate state keeps few digits of 1 - y (4e-12 from 1,
// about 4), the dynamics' y(1 - y) carry that rounding, and so does J:
// fig5b's double J is off by 1e-4 (SPEC §7). Where the trajectory came within
// 1e-8 of 1, J is evaluated again in extended precision, the same discretised
// J with 11 more bits, and a visible difference is reported with both values.
static_assert(std::numeric_limits<long double>::digits > 53,
              "long double must be wider than double");
template <class Problem>
std::optional<std::string> rounding_warning(const Passes<Problem>& passes,
                                            const std::vector<double>& u, double J) {
  if constexpr (Problem::logit) {
    return std::nullopt;  // logit coordinates hold 1 - y to full relative precision
  } else {
    constexpr double kFewDigits = 1e-8;
    double gap = 1;
    long at = 0;
    int component = 0;
    const auto& half = passes.half_grid();
    for (long k = 0; k < static_cast<long>(half.size()); ++k)
      for (int j = 0; j < Problem::nx; ++j)
        if (1 - half[k][j] < gap) gap = 1 - half[k][j], at = k, component = j;
    if (gap >= kFewDigits) return std::nullopt;
    const long double extended = forward_J<long double>(
        passes.problem(), passes.state_at(0).template cast<long double>(), u, passes.dt());
    const double J_extended = static_cast<double>(extended);
    if (std::abs(J_extended - J) <= 1e-9 * std::max(1.0, std::abs(J))) return std::nullopt;
    const char* name = component == 0 ? "x" : component == 1 ? "n" : "o";
    const double digits = std::floor(std::log10(gap / 0x1p-53));
    char text[400];
    std::snprintf(text, sizeof text,
                  "J is %.7f in double but %.7f in extended precision (the same discretised "
                  "J): %s came within %.2g of 1 at t = %g, where 1 - %s keeps about %.0f digits; "
                  "solver.coordinates = \"logit\" keeps them",
                  J, J_extended, name, gap, 0.5 * static_cast<double>(at) * passes.dt(), name,
                  digits);
    return text;
  }
}

// The final state as (logit x, logit n, o), where the continuation starts.
template <class Problem>
LogitState end_state(const Passes<Problem>& passes) {
  const auto z = passes.state_at(passes.intervals());
  const auto y = Problem::to_plain(z);
  return Problem::logit ? LogitState{z[0], z[1], y[Problem::nx - 1]}
                        : LogitState{logit(y[0]), logit(y[1]), y[Problem::nx - 1]};
}

}  // namespace
}  // namespace detail

namespace {

// One run of Algorithm 1 in one set of coordinates.
struct Attempt {
  Coordinates coordinates;  // plain or logit
  detail::CornerGuard corner_guard;
};
struct AttemptOutcome {
  SolveResult result;
  detail::LogitState end;  // the final state as (logit x, logit n, o), for the continuation
  bool discarded = false;  // stopped, its final passes skipped (SolveHooks::discard_stopped)
};

AttemptOutcome solve_in(const ProblemSpec& spec, const Grid& grid, const SolveHooks& hooks,
                        Attempt attempt) {
  using namespace detail;
  const long N = grid.intervals;
  const bool logit = attempt.coordinates == Coordinates::logit;
  return with_problem(spec, logit, [&](const auto& problem) {
    using Problem = std::decay_t<decltype(problem)>;
    Passes<Problem> passes(problem, initial_state<Problem>(spec), grid.dt, N);
    const bool sign_feedback = spec.solver.initial_guess.kind == GuessKind::sign_feedback;
    // A solver per method; both leave `passes` holding the returned control's passes.
    auto u0 = initial_guess(spec, passes);
    AttemptOutcome out{};
    SolveResult& res = out.result;
    MethodOutcome method;
    if (spec.constraints) {
      FloorOutcome f = floor_solve(passes, spec, std::move(u0), hooks, attempt.corner_guard);
      method = std::move(f.method);
      if (!method.history.empty()) res.constraints = std::move(f.report);
    } else {
      method = spec.solver.method == SolverMethod::lbfgsb
                   ? lbfgsb(passes, spec, std::move(u0), hooks, attempt.corner_guard)
                   : climb(passes, spec, std::move(u0), hooks, attempt.corner_guard);
    }
    res.coordinates = attempt.coordinates;
    res.status = method.status;
    res.breakdown = std::move(method.breakdown);
    res.history = std::move(method.history);
    res.stats.forward_passes = method.forward_passes + (sign_feedback ? 1 : 0);
    res.stats.backward_passes = method.backward_passes;
    res.stats.gradient_passes = method.gradient_passes;
    const bool abandoned =
        res.status == SolveStatus::breakdown && attempt.corner_guard == CornerGuard::on;
    if (!res.has_solution() || abandoned) return out;
    res.J = res.history.back().J;
    res.theta = res.history.back().theta;
    res.u = std::move(method.u);
    out.discarded =
        res.status == SolveStatus::cancelled && hooks.discard_stopped && hooks.discard_stopped();
    if (out.discarded) return out;
    if (spec.solver.sensitivities) {
      // One reverse sweep along the final pass; hill_climb's final gradient is its dJ/du.
      std::vector<double> grad;
      res.sensitivities = sensitivities(spec, passes, res, grad);
      ++res.stats.gradient_passes;
      if (method.gradient.empty()) method.gradient = std::move(grad);
      if (res.sensitivities.empty())
        res.warnings.emplace_back("sensitivities: the adjoint overflowed; none are given");
    }
    if (method.gradient.empty()) {  // hill_climb: one reverse sweep along the final pass
      method.gradient.resize(N);
      exact_gradient(passes, res.u, method.gradient);
      ++res.stats.gradient_passes;
    }
    res.gradient_norm = projected_gradient_norm(res.u, method.gradient,
                                                control_bounds(spec.problem, spec.u_max), grid.dt);
    fill_solution(passes, res);
    if (const Stiffness s = stiffness(passes, res.u); s.measure > 1) {
      char text[240];
      std::snprintf(text, sizeof text,
                    "the dynamics are stiff at this dt: ||df/dy|| dt reaches %.3g at t = %g "
                    "(RK4 is stable only below 2.8 and accurate well below 1); reduce solver.dt",
                    s.measure, s.t);
      res.warnings.emplace_back(text);
    }
    if (auto text = rounding_warning(passes, res.u, res.J))
      res.warnings.push_back(std::move(*text));
    out.end = end_state(passes);
    return out;
  });
}

// One start: the spec's initial_guess, in the coordinates it asks for.
SolveResult solve_one(const ProblemSpec& spec, const Grid& grid, const SolveHooks& hooks) {
  using detail::CornerGuard;

  AttemptOutcome attempt;
  switch (spec.solver.coordinates) {
    case Coordinates::plain:
      attempt = solve_in(spec, grid, hooks, {Coordinates::plain, CornerGuard::off});
      break;
    case Coordinates::logit:
      attempt = solve_in(spec, grid, hooks, {Coordinates::logit, CornerGuard::off});
      break;
    case Coordinates::automatic:
      attempt = solve_in(spec, grid, hooks, {Coordinates::plain, CornerGuard::on});
      if (attempt.result.status == SolveStatus::breakdown) {
        const Restart restart{Coordinates::logit,
                              "in plain coordinates " + attempt.result.breakdown};
        if (hooks.on_restart) hooks.on_restart(restart);
        const SolveStats abandoned = attempt.result.stats;
        attempt = solve_in(spec, grid, hooks, {Coordinates::logit, CornerGuard::off});
        attempt.result.stats.forward_passes += abandoned.forward_passes;
        attempt.result.stats.backward_passes += abandoned.backward_passes;
        attempt.result.stats.gradient_passes += abandoned.gradient_passes;
        attempt.result.warnings.push_back(
            "solved in logit coordinates: " + restart.reason +
            " (solver.coordinates = \"plain\" forces the paper's scheme)");
      }
      break;
  }
  SolveResult& r = attempt.result;

  if (grid.after_intervals > 0 && r.has_solution() && !attempt.discarded)
    r.after =
        detail::integrate_logit(spec, attempt.end, spec.horizon, grid.dt, grid.after_intervals, {});
  const std::vector<std::string> game_warnings = warnings(spec.game);
  r.warnings.insert(r.warnings.begin(), game_warnings.begin(), game_warnings.end());
  if (r.status == SolveStatus::breakdown)
    r.warnings.push_back("numerical breakdown: " + r.breakdown);
  return r;
}

StartOutcome outcome_of(const InitialGuess& guess, const SolveResult& r) {
  StartOutcome o;
  o.guess = guess;
  o.solved = r.has_solution();
  o.status = r.status;
  if (o.solved) o.J = r.J, o.theta = r.theta, o.gradient_norm = r.gradient_norm;
  o.iterations = r.iterations_done();
  return o;
}

// Whether start a beats start b: the larger J; with a floor, a feasible
// start before an infeasible one, and among infeasible ones the higher floor
// held (the max-min problem's objective).
bool beats(const SolveResult& a, const SolveResult& b) {
  if (a.constraints && b.constraints) {
    const ConstraintReport &ca = *a.constraints, &cb = *b.constraints;
    if (ca.feasible != cb.feasible) return ca.feasible;
    if (ca.n_min_max || !ca.feasible) return ca.n_held > cb.n_held;
  }
  return a.J > b.J;
}

// The sensitivities of a finished result, from a forward pass of its own
// along r.u in r's coordinates.
void add_sensitivities(const ProblemSpec& spec, const Grid& grid, SolveResult& r) {
  using namespace detail;
  with_problem(spec, r.coordinates == Coordinates::logit, [&](const auto& problem) {
    using Problem = std::decay_t<decltype(problem)>;
    Passes<Problem> passes(problem, initial_state<Problem>(spec), grid.dt, grid.intervals);
    if (!std::isfinite(passes.forward(r.u))) return;
    std::vector<double> grad;
    r.sensitivities = sensitivities(spec, passes, r, grad);
  });
  if (r.sensitivities.empty())
    r.warnings.emplace_back("sensitivities: the adjoint overflowed; none are given");
}

// Multi-start: every start solved on its own (each exactly as a single-start
// solve of that guess, so the outcome does not depend on the thread count),
// the largest J returned, ties to the lowest index. Only the best result so
// far is kept whole: a finished start leaves its outcome and hands its
// arrays back, so memory grows with the threads, not with the starts.
SolveResult solve_starts(const ProblemSpec& spec, const Grid& grid, const SolveHooks& hooks) {
  const std::vector<InitialGuess>& starts = spec.solver.starts;
  const std::size_t M = starts.size();
  const std::size_t threads = solve_threads(spec.solver);

  ProblemSpec single = spec;  // each start's spec, without every start's guess in it
  single.solver.starts.clear();
  single.solver.sensitivities = false;  // the returned start's alone, once, below

  std::vector<StartOutcome> outcomes(M);
  std::vector<bool> ran(M, false);
  SolveStats stats;
  std::optional<std::size_t> best;  // the largest J so far, ties to the lowest index
  std::optional<SolveResult> kept;  // best's result, or start 0's while none has a solution
  std::atomic<std::size_t> next{0};
  std::atomic<bool> cancelled{false};
  std::mutex hooks_mutex;  // the caller's hooks are called from one thread at a time
  std::mutex results_mutex;
  SolveHooks inner;  // per-start iterates are not reported (they would interleave)
  inner.cancel_requested = [&] {
    if (cancelled) return true;
    std::lock_guard<std::mutex> lock(hooks_mutex);
    if (hooks.cancel_requested && hooks.cancel_requested()) cancelled = true;
    return cancelled.load();
  };
  if (hooks.discard_stopped)
    inner.discard_stopped = [&] {
      std::lock_guard<std::mutex> lock(hooks_mutex);
      return hooks.discard_stopped();
    };
  std::exception_ptr failure;
  auto work = [&] {
    try {
      for (std::size_t i; (i = next++) < M && !cancelled;) {
        ProblemSpec one = single;
        one.solver.initial_guess = starts[i];
        SolveResult r = solve_one(one, grid, inner);
        const StartOutcome outcome = outcome_of(starts[i], r);
        {
          std::lock_guard<std::mutex> lock(results_mutex);
          ran[i] = true;
          outcomes[i] = outcome;
          stats.forward_passes += r.stats.forward_passes;
          stats.backward_passes += r.stats.backward_passes;
          stats.gradient_passes += r.stats.gradient_passes;
          const bool better =
              r.has_solution() && (!best || beats(r, *kept) || (!beats(*kept, r) && i < *best));
          if (better) {
            best = i;
            kept = std::move(r);
          } else if (!best && i == 0) {
            kept = std::move(r);  // returned when no start has a solution
          }
        }
        if (hooks.on_start) {
          std::lock_guard<std::mutex> lock(hooks_mutex);
          hooks.on_start(static_cast<int>(i), outcome);
        }
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(hooks_mutex);
      if (!failure) failure = std::current_exception();
      cancelled = true;
    }
  };
  // A thread the system will not create (a process or memory limit) is not
  // an error of the solve: the starts run on the threads that did start,
  // and the outcome is the same, as it is for any thread count.
  std::vector<std::thread> pool;
  std::string refused;
  for (std::size_t t = 1; t < threads; ++t) {
    try {
      pool.emplace_back(work);
    } catch (const std::system_error& e) {
      refused = e.what();
      break;
    }
  }
  work();
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);

  for (std::size_t i = 0; i < M; ++i)
    if (!ran[i]) {  // cancelled before it began
      outcomes[i] = StartOutcome{};
      outcomes[i].guess = starts[i];
      outcomes[i].status = SolveStatus::cancelled;
    }
  SolveResult r = kept ? std::move(*kept) : SolveResult{};
  if (!best && !ran[0]) r = SolveResult{}, r.status = SolveStatus::cancelled;
  if (cancelled) r.status = SolveStatus::cancelled;
  if (spec.solver.sensitivities && best && !r.trajectory.t.empty()) {
    add_sensitivities(spec, grid, r);
    ++stats.forward_passes, ++stats.gradient_passes;
  }
  r.stats = stats;
  r.starts = std::move(outcomes);
  if (!refused.empty())
    r.warnings.push_back("multi-start: " + std::to_string(pool.size() + 1) + " of " +
                         std::to_string(threads) + " threads ran the starts (the system refused " +
                         "another: " + refused + ")");
  if (best)
    r.warnings.push_back("multi-start: start " + std::to_string(*best) + " of " +
                         std::to_string(M) + " has the largest J");
  return r;
}

}  // namespace

void replay(const ProblemSpec& spec, SolveResult& r) {
  using namespace detail;
  const Grid grid = validated_grid(spec);
  if (static_cast<long>(r.u.size()) != grid.intervals)
    throw InvalidSpec("/control/values", values_length_message(grid.intervals, r.u.size()));
  const bool logit = r.coordinates == Coordinates::logit;
  const LogitState end = with_problem(spec, logit, [&](const auto& problem) {
    using Problem = std::decay_t<decltype(problem)>;
    Passes<Problem> passes(problem, initial_state<Problem>(spec), grid.dt, grid.intervals);
    passes.forward(r.u);
    passes.backward(r.u);
    fill_solution(passes, r);
    // Along the same forward pass as the solve's, so the same numbers; a
    // stored result already carries the solve's warning if there were none.
    if (spec.solver.sensitivities) {
      std::vector<double> grad;
      r.sensitivities = sensitivities(spec, passes, r, grad);
    }
    return end_state(passes);
  });
  r.sensitivities_of =
      r.convergence == Convergence::converged ? SensitivityOf::optimum : SensitivityOf::control;
  r.after = {};
  if (grid.after_intervals > 0)
    r.after = integrate_logit(spec, end, spec.horizon, grid.dt, grid.after_intervals, {});
}

SolveResult solve(const ProblemSpec& spec, const SolveHooks& hooks) {
  const Grid grid = validated_grid(spec);
  const auto started = std::chrono::steady_clock::now();
  SolveResult r =
      spec.solver.starts.empty() ? solve_one(spec, grid, hooks) : solve_starts(spec, grid, hooks);
  r.stats.solve_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count();
  // Judged once, on what is returned (a multi-start's best start, or its
  // cancel), so every front end shows the same verdict.
  ConvergenceVerdict verdict = judge_convergence(spec.solver, r);
  r.convergence = verdict.verdict;
  r.convergence_reason = std::move(verdict.reason);
  r.sensitivities_of =
      r.convergence == Convergence::converged ? SensitivityOf::optimum : SensitivityOf::control;
  return r;
}

}  // namespace otoc
