// What a solve or a simulation returns: a status plus data, never NaN or Inf.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "otoc/regime.hpp"
#include "otoc/spec.hpp"

namespace otoc {

// Why a solve stopped (`iterations`: the iteration budget, or for lbfgsb
// the evaluation budget, ran out; `tolerance`: a convergence test passed;
// `line_search_stalled`: no trial step improved J; `cancelled`: SolveHooks::cancel_requested
// said stop; `time_limit`: a front end stopped it so at its time limit, and says
// so with this status rather than the cancel's). `breakdown` is a numerical failure (a state
// leaving the open box, an overflowing costate): the result then holds the last iterate that was
// still sound, or no iterate at all (see has_solution()).
enum class SolveStatus {
  iterations,
  tolerance,
  line_search_stalled,
  cancelled,
  breakdown,
  time_limit
};
inline constexpr SolveStatus kSolveStatuses[] = {
    SolveStatus::iterations, SolveStatus::tolerance, SolveStatus::line_search_stalled,
    SolveStatus::cancelled,  SolveStatus::breakdown, SolveStatus::time_limit};
const char* name(SolveStatus);

// Whether the returned control is a solution, judged once, here, by
// judge_convergence() below; front ends show it and never judge themselves.
// `converged`: a convergence test passed, or the run's stationarity measure
// fell far enough (the rule is at judge_convergence); `not_converged`: the
// solve stopped (budget or stalled line search) while that measure says it
// had not settled; `undetermined`: the solve was cut short (cancel, breakdown)
// or has no iterate, so nothing is claimed either way.
enum class Convergence { converged, not_converged, undetermined };
inline constexpr Convergence kConvergences[] = {Convergence::converged, Convergence::not_converged,
                                                Convergence::undetermined};
const char* name(Convergence);

// One entry per iterate u_k, k = 0..K. `step` is beta^l taken from u_k to
// u_{k+1}; it is empty for the last iterate (no step was taken from it).
struct IterationRecord {
  int k = 0;
  double J = 0;
  double theta = 0;
  std::optional<double> step;
  int backtracks = 0;  // l of the accepted step (lbfgsb: line-search trials after the first)
};

// States on the grid t_i = i*dt, i = 0..N. `o` is empty for the game model.
struct Trajectory {
  std::vector<double> t, x, n, o;
};

// The solver abandoned every iterate reported so far and starts again from
// k = 0: with coordinates "auto", the plain attempt stopped being trustworthy
// and the problem is solved anew in logit coordinates.
struct Restart {
  Coordinates coordinates = Coordinates::logit;  // of the new attempt
  std::string reason;
};

// Counted over every attempt of a solve (a restart's abandoned one included).
// Every method counts the same way: a forward pass is one integration of the
// state and J, a backward pass one RK4 costate sweep (Theta and u* need it),
// a gradient pass one reverse sweep through the RK4 stages (the exact
// gradient: each lbfgsb evaluation, and once at the end of hill_climb for
// gradient_norm). A multi-start solve sums them over its starts.
struct SolveStats {
  long forward_passes = 0;
  long backward_passes = 0;
  long gradient_passes = 0;
  double solve_ms = 0;
  long passes() const { return forward_passes + backward_passes + gradient_passes; }
};

// One start of a multi-start solve.
struct StartOutcome {
  InitialGuess guess;
  bool solved = false;  // false: it broke down at u_0, or was cancelled before it began
  double J = 0, theta = 0, gradient_norm = 0;
  SolveStatus status = SolveStatus::iterations;
  int iterations = 0;  // iterations done (its last iterate's k)
};

// A floor's outcome (SPEC §8), in every constrained result. Multipliers are
// over the state grid t_j = j dt/2, j = 0..2N, per unit time: the discrete
// Lagrangian is J + sum_j (dt/2) mu_j (n_j - n_min).
struct ConstraintReport {
  double n_min = 0;        // the floor asked for (unused when n_min_max)
  bool n_min_max = false;  // "n_min": "max", the max-min problem
  std::optional<double> x_min;
  double n_held = 0;  // the lowest n of the returned control on the state grid
  bool feasible = false;
  double max_violation = 0;  // max_j (n_min - n_j)^+ (and x's)
  std::vector<double> multipliers, x_multipliers;
  std::vector<std::array<double, 2>> active_arcs;  // [t_start, t_end] where a multiplier is > 0
  double kkt_residual = 0;      // max of stationarity per unit time, complementarity, violation
  std::optional<double> price;  // dJ*/dn_min = -sum_j (dt/2) mu_j; a feasible floor's only
  int outer_iterations = 0;
  // The augmented Lagrangian's penalty weight at the returned round (0: none,
  // the max-min search's result): with the multipliers, a neighbour's warm start.
  double penalty = 0;
};

// What a result's sensitivities are of, from its convergence verdict: of the
// optimal value J* (a converged control, where by the envelope theorem dJ/dp
// at the control is dJ*/dp), or only of this control's J.
enum class SensitivityOf { optimum, control };
inline constexpr SensitivityOf kSensitivityOfs[] = {SensitivityOf::optimum, SensitivityOf::control};
const char* name(SensitivityOf);

// dJ/dp of the discretised J at the returned control, exact to rounding (one
// reverse sweep of the discrete adjoint), and the elasticity (p / J) dJ/dp,
// none where p or J is 0. For u_max, a bound rather than a term of J, dJ is
// the sum of the active bounds' multipliers: the derivative of J when the
// components of u on a bound move with it (SPEC §9). With a floor, dJ is
// that of the discrete Lagrangian at the floor's multipliers.
struct Sensitivity {
  Parameter parameter = Parameter::theta;
  double value = 0;  // p in the spec
  double dJ = 0;
  std::optional<double> elasticity;
};

struct SolveResult {
  Coordinates coordinates = Coordinates::plain;  // what was integrated (plain or logit)
  double J = 0;                                  // J(u_final)
  double theta = 0;                              // Theta(u_final)
  // The max-norm of the projected exact gradient of the discretised J per
  // unit time, max_i |P dJ/du_i| / dt (components pushing out of the control
  // set at a bound count 0): comparable with dH/du; 0 at a KKT point.
  double gradient_norm = 0;
  SolveStatus status = SolveStatus::iterations;
  std::string breakdown;  // status == breakdown: what broke down, in words
  // The verdict of judge_convergence() and why, in one line a page can show.
  Convergence convergence = Convergence::undetermined;
  std::string convergence_reason;
  std::vector<IterationRecord> history;
  Trajectory trajectory;  // under u_final, N+1 points
  std::vector<double> u;  // u_final, N values (one per interval)
  // Costate, N+1 points, in the coordinates solved in: for logit the first two
  // are lambda_xi = lambda_x x(1-x) and lambda_eta = lambda_n n(1-n).
  std::vector<double> lambda_x, lambda_n, lambda_o;
  std::vector<double> switching_function;  // incentive: phi(t_i), N+1 points
  std::vector<double> switching_times;     // incentive bang-bang: zeros of phi
  Trajectory after;                        // uncontrolled continuation
  SolveStats stats;
  std::vector<std::string> warnings;
  std::vector<StartOutcome> starts;             // multi-start: every start, in solver.starts order
  std::optional<ConstraintReport> constraints;  // a spec with a floor
  // solver.sensitivities: one per parameter of the problem kind, in
  // kParameters order; empty otherwise, or without a solution.
  std::vector<Sensitivity> sensitivities;
  SensitivityOf sensitivities_of = SensitivityOf::control;

  // False only after a breakdown at u_0: then J, theta and every array are empty.
  bool has_solution() const { return !history.empty(); }
  int iterations_done() const { return has_solution() ? history.back().k : 0; }
};

// The verdict on a finished solve from what the result holds (status,
// history's Theta, gradient_norm) and the settings it was solved with
// (method and tolerances, which the reason quotes). solve() sets
// SolveResult::convergence and convergence_reason from it; a store that kept
// a result without them can judge it again the same way.
// lbfgsb has settled when gradient_norm is at most this: no lbfgsb result is
// `converged` above it, and lbfgsb's f_tolerance and theta_tolerance tests
// stop a solve only below it (docs/solvers.md gives the measurements).
inline constexpr double kLbfgsbSettledGradient = 1e-3;

struct ConvergenceVerdict {
  Convergence verdict = Convergence::undetermined;
  std::string reason;
};
ConvergenceVerdict judge_convergence(const SolverOptions&, const SolveResult&);
// A solve a front end stopped at its time limit (status cancelled, through
// SolveHooks::cancel_requested): its status becomes time_limit and its
// verdict is judged again on that status.
void mark_time_limit(const SolverOptions&, SolveResult&);

struct SimulationResult {
  Trajectory trajectory;
  std::vector<double> u;  // the fixed control, if any
  Regime regime;
  std::vector<std::string> warnings;
};

}  // namespace otoc
