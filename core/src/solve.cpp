#include <chrono>
#include <cmath>
#include <cstdio>

#include "hill_climb.hpp"
#include "logit_problems.hpp"
#include "otoc/solver.hpp"
#include "otoc/validate.hpp"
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
  Trajectory& tr = r.trajectory;
  tr.t.resize(points), tr.x.resize(points), tr.n.resize(points);
  r.lambda_x.resize(points), r.lambda_n.resize(points);
  if (opinion) tr.o.resize(points), r.lambda_o.resize(points);
  for (long i = 0; i <= N; ++i) {
    const auto y = Problem::to_plain(passes.state_at(i));
    const auto& l = passes.costate_at(i);
    tr.t[i] = static_cast<double>(i) * dt;
    tr.x[i] = y[0], tr.n[i] = y[1];
    r.lambda_x[i] = l[0], r.lambda_n[i] = l[1];
    if constexpr (opinion) tr.o[i] = y[2], r.lambda_o[i] = l[2];
  }
  if constexpr (Problem::nx == 2) {
    r.switching_function.resize(points);
    for (long i = 0; i <= N; ++i)
      r.switching_function[i] =
          passes.problem().switching_function(passes.state_at(i), passes.costate_at(i));
    if (passes.problem().C2 == 0) r.switching_times = zero_crossings(r.switching_function, dt);
  }
}

}  // namespace
}  // namespace detail

namespace {

// Algorithm 1 in one set of coordinates; `guard` makes a plain solve throw
// PlainCoordinatesFailed where plain coordinates stop being trustworthy.
// `end` receives the final state as (logit x, logit n, o) for the continuation.
SolveResult solve_in(const ProblemSpec& spec, const SolveHooks& hooks, bool logit, bool guard,
                     detail::LogitState& end) {
  using namespace detail;
  const long N = grid_intervals(spec.horizon, spec.solver.dt);
  return with_problem(spec, logit, [&](const auto& problem) {
    using Problem = std::decay_t<decltype(problem)>;
    Passes<Problem> passes(problem, initial_state<Problem>(spec), spec.solver.dt, N);
    const bool sign_feedback = spec.solver.initial_guess.kind == GuessKind::sign_feedback;
    auto outcome = climb(passes, spec, initial_guess(spec, passes), hooks, guard);
    SolveResult res;
    res.coordinates = logit ? Coordinates::logit : Coordinates::plain;
    res.status = outcome.status;
    res.history = std::move(outcome.history);
    res.J = res.history.back().J;
    res.theta = res.history.back().theta;
    res.u = std::move(outcome.u);
    res.stats.forward_passes = outcome.forward_passes + (sign_feedback ? 1 : 0);
    res.stats.backward_passes = outcome.backward_passes;
    fill_solution(passes, res);
    if (const Stiffness s = stiffness(passes, res.u); s.measure > 1) {
      char text[240];
      std::snprintf(text, sizeof text,
                    "the dynamics are stiff at this dt: ||df/dy|| dt reaches %.3g at t = %g "
                    "(RK4 is stable only below 2.8 and accurate well below 1); reduce solver.dt",
                    s.measure, s.t);
      res.warnings.emplace_back(text);
    }
    const auto z = passes.state_at(N);
    const auto y = Problem::to_plain(z);
    end = Problem::logit
              ? detail::LogitState{z[0], z[1], y[Problem::nx - 1]}
              : detail::LogitState{detail::logit(y[0]), detail::logit(y[1]), y[Problem::nx - 1]};
    return res;
  });
}

}  // namespace

SolveResult solve(const ProblemSpec& spec, const SolveHooks& hooks) {
  if (auto errors = validate(spec); !errors.empty()) throw InvalidSpec(std::move(errors));
  const auto started = std::chrono::steady_clock::now();
  const Coordinates asked = spec.solver.coordinates;

  SolveResult r;
  detail::LogitState end{};
  std::string switched;
  if (asked == Coordinates::logit) {
    r = solve_in(spec, hooks, true, false, end);
  } else {
    try {
      r = solve_in(spec, hooks, false, asked == Coordinates::automatic, end);
    } catch (const detail::PlainCoordinatesFailed& failure) {
      switched = failure.reason;
      r = solve_in(spec, hooks, true, false, end);
    }
  }

  if (spec.after_horizon > 0) {
    r.after = detail::integrate_model(model_of(spec.problem), spec.game, end, spec.horizon,
                                      spec.solver.dt,
                                      grid_intervals(spec.after_horizon, spec.solver.dt), nullptr);
  }
  const std::vector<std::string> game_warnings = warnings(spec.game);
  r.warnings.insert(r.warnings.begin(), game_warnings.begin(), game_warnings.end());
  if (!switched.empty())
    r.warnings.push_back("solved in logit coordinates: in plain coordinates " + switched +
                         " (solver.coordinates = \"plain\" forces the paper's scheme)");
  r.stats.solve_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count();
  return r;
}

}  // namespace otoc
