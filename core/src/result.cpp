#include "otoc/result.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace otoc {

const char* name(SolveStatus s) {
  switch (s) {
    case SolveStatus::iterations: return "iterations";
    case SolveStatus::tolerance: return "tolerance";
    case SolveStatus::line_search_stalled: return "line_search_stalled";
    case SolveStatus::cancelled: return "cancelled";
    case SolveStatus::breakdown: return "breakdown";
    case SolveStatus::time_limit: return "time_limit";
  }
  return "?";
}

const char* name(Convergence c) {
  switch (c) {
    case Convergence::converged: return "converged";
    case Convergence::not_converged: return "not_converged";
    case Convergence::undetermined: return "undetermined";
  }
  return "?";
}

const char* name(SensitivityOf s) {
  switch (s) {
    case SensitivityOf::optimum: return "optimum";
    case SensitivityOf::control: return "control";
  }
  return "?";
}

namespace {

// Theta has settled when |Theta_K| is at most a hundredth of the largest
// |Theta| of the run, or at most 1e-6. Why this measure and these numbers:
// Algorithm 1 stops at the iteration limit K whether or not it has settled
// (its own test, solver.theta_tolerance, is 0 by default and rarely passes),
// and Theta, the paper's measure of the distance from the maximum principle,
// falls by orders of magnitude as it climbs (fig4a: 3500-fold in its 20
// published iterations, fig2a 2000-fold in 40), while a run cut short ends
// within a factor of ten or so of where it started (fig4a at 10 iterations:
// 55-fold). Theta carries J's units and scale, so the test is relative to
// the run itself; the 1e-6 floor is for a run that starts at or near its
// optimum, whose largest |Theta| is already small.
constexpr double kThetaFall = 1e-2;
constexpr double kThetaFloor = 1e-6;
// lbfgsb climbs the discretised J by its exact gradient, so its measure is
// gradient_norm (0 at a KKT point, in the units of dH/du), and it is
// converged only at or below kLbfgsbSettledGradient (1e-3), whichever test
// stopped it: run to its own tests it ends below 1e-4 on the presets (fig4a
// 1.6e-6, fig4b 1.2e-7, fig5a 1.1e-6, fig2a 8.8e-5), and above 3e-3 while
// still climbing (fig4a at 10 iterations 3.0e-3). Its relative-gain test can
// pass while it climbs: a step cut short by the line search, or a control
// held just off its bound, gains little where an ordinary step still gains
// (an awareness problem once stopped so at gradient_norm 6.2e-3, J 8.8e-5
// below its optimum). hill_climb is not held to it: Algorithm 1 goes to the
// continuous problem's maximum principle, not the discretised problem's KKT
// point, and keeps a gradient_norm of 3e-4 to 3e-3 even when it stalls (fig2b
// at Theta = 0 has 3.7e-3).
constexpr double kGradientSettled = kLbfgsbSettledGradient;

std::string verdict_text(const char* fmt, auto... args) {
  char text[768];
  std::snprintf(text, sizeof text, fmt, args...);
  return text;
}

// What the last iteration gained, relative as f_tolerance measures it: (J_K -
// J_{K-1}) / max(1, |J_K|); 0 with a single iterate.
double relative_gain(const SolveResult& r) {
  const std::size_t n = r.history.size();
  if (n < 2) return 0;
  const double J = r.history[n - 1].J;
  return (J - r.history[n - 2].J) / std::max(1.0, std::abs(J));
}

}  // namespace

ConvergenceVerdict judge_convergence(const SolverOptions& solver, const SolveResult& r) {
  using C = Convergence;
  const bool lbfgsb = solver.method == SolverMethod::lbfgsb;
  if (!r.has_solution())
    return {C::undetermined,
            "Undetermined: the solve stopped before its first iterate u₀ was "
            "complete, so there is nothing to judge."};
  const int K = r.iterations_done();
  if (const auto& c = r.constraints;
      c && r.status != SolveStatus::cancelled && r.status != SolveStatus::breakdown) {
    // A floor: the KKT conditions of the discretised constrained problem
    // (stationarity of J + sum h mu_j c_j per unit time, complementarity,
    // violation), where gradient_norm is the Lagrangian's.
    // The max-min search (n_min "max", or a floor the rounds could not
    // hold) has no optimality test: its floor is the highest it found.
    if (c->n_min_max)
      return {C::not_converged,
              verdict_text("Not converged: n_held = %.6g is the highest floor the max-min "
                           "search (a soft minimum of n at growing weight, %d rounds) found; no "
                           "test shows that no control holds more.",
                           c->n_held, K)};
    if (!c->feasible)
      return {C::not_converged,
              verdict_text("Not converged: no control holding n_min = %.6g was found (%s); the "
                           "returned control is the max-min search's, holding n >= %.6g.",
                           c->n_min,
                           r.constraints->n_held < c->n_min && c->max_violation > 0
                               ? "the floor binds at t = 0 or the rounds' violation stalled"
                               : "the rounds' violation stalled",
                           c->n_held)};
    if (r.status == SolveStatus::tolerance)
      return {C::converged,
              verdict_text("Converged: the floor's KKT residual %.3g is at most 1e-6 after %d "
                           "augmented-Lagrangian rounds (gradient_norm = %.3g, max_violation = "
                           "%.3g).",
                           c->kkt_residual, K, r.gradient_norm, c->max_violation)};
    return {C::not_converged,
            verdict_text("Not converged: the floor's KKT residual %.3g is above 1e-6 after %d "
                         "augmented-Lagrangian rounds (gradient_norm = %.3g, max_violation = "
                         "%.3g). Raise the iterations K or solver.lbfgsb.max_evaluations.",
                         c->kkt_residual, K, r.gradient_norm, c->max_violation)};
  }
  double largest = 0;
  for (const IterationRecord& it : r.history) largest = std::max(largest, std::abs(it.theta));
  const double last = std::abs(r.history.back().theta);
  switch (r.status) {
    case SolveStatus::cancelled:
      // Cut short on request: the iterate is the last complete one, and how
      // far it had come says nothing about where the solver would have stopped.
      return {C::undetermined,
              verdict_text("Undetermined: cancelled at k = %d (|Θ| = %.3g, gradient_norm = %.3g) "
                           "before the solver's own stopping test.",
                           K, last, r.gradient_norm)};
    case SolveStatus::time_limit:
      return {C::undetermined,
              verdict_text("Undetermined: stopped at the time limit at k = %d (|Θ| = %.3g, "
                           "gradient_norm = %.3g) before the solver's own stopping test.",
                           K, last, r.gradient_norm)};
    case SolveStatus::breakdown:
      // The numbers failed (the warnings say how); the last sound iterate is
      // returned, and no test ran on it.
      return {C::undetermined,
              verdict_text("Undetermined: a numerical breakdown stopped the solve at k = %d; the "
                           "result is the last sound iterate (|Θ| = %.3g).",
                           K, last)};
    case SolveStatus::tolerance:
      // The method's own convergence test passed: say which one.
      if (lbfgsb) {
        const std::string test =
            r.gradient_norm <= solver.lbfgsb.gradient_tolerance
                ? verdict_text("gradient_norm reached solver.lbfgsb.gradient_tolerance = %.3g",
                               solver.lbfgsb.gradient_tolerance)
            : last <= solver.theta_tolerance
                ? verdict_text("|Θ| = %.3g reached solver.theta_tolerance = %.3g", last,
                               solver.theta_tolerance)
                : verdict_text(
                      "the last iteration raised J by %.3g times max(1, |J|), within "
                      "solver.lbfgsb.f_tolerance = %.3g",
                      relative_gain(r), solver.lbfgsb.f_tolerance);
        if (r.gradient_norm > kGradientSettled)
          return {C::not_converged,
                  verdict_text("Not converged: %s at k = %d, but gradient_norm = %.3g is above %g "
                               "(0 at a KKT point of the discretised problem): an ordinary step "
                               "still raises J.",
                               test.c_str(), K, r.gradient_norm, kGradientSettled)};
        return {C::converged, verdict_text("Converged: %s at k = %d (gradient_norm = %.3g).",
                                           test.c_str(), K, r.gradient_norm)};
      }
      return {C::converged, verdict_text("Converged: |Θ| = %.3g reached solver.theta_tolerance = "
                                         "%.3g at k = %d (Θ = 0 is the maximum principle).",
                                         last, solver.theta_tolerance, K)};
    case SolveStatus::iterations:
    case SolveStatus::line_search_stalled: break;
  }
  const char* stop = r.status == SolveStatus::line_search_stalled
                         ? "a stalled line search"
                         : (lbfgsb ? "its budget (the iteration limit K or "
                                     "solver.lbfgsb.max_evaluations)"
                                   : "the iteration limit K");
  const char* remedy = r.status == SolveStatus::line_search_stalled
                           ? "Start from another u₀, or try solver.coordinates \"logit\"."
                           : (lbfgsb ? "Raise the iterations K or solver.lbfgsb.max_evaluations."
                                     : "Raise the iterations K, or start from another u₀.");
  if (last > kThetaFloor && last > kThetaFall * largest)
    return {C::not_converged,
            verdict_text("Not converged: stopped by %s at k = %d with |Θ| = %.3g, not below a "
                         "hundredth of the largest |Θ| of the run (%.3g); Θ = 0 is the maximum "
                         "principle. %s",
                         stop, K, last, largest, remedy)};
  if (lbfgsb && r.gradient_norm > kGradientSettled) {
    // When J had flattened too, say so: both figures, the gain that passed
    // f_tolerance and the gradient that did not agree.
    const double gain = relative_gain(r);
    const std::string flat =
        K > 0 && gain <= solver.lbfgsb.f_tolerance
            ? verdict_text(
                  " J had flattened (the last iteration raised it by %.3g times "
                  "max(1, |J|), within solver.lbfgsb.f_tolerance = %.3g) while the "
                  "gradient says an ordinary step still raises it.",
                  gain, solver.lbfgsb.f_tolerance)
            : std::string();
    return {C::not_converged,
            verdict_text("Not converged: stopped by %s at k = %d with gradient_norm = %.3g, above "
                         "%g (0 at a KKT point of the discretised problem).%s %s",
                         stop, K, r.gradient_norm, kGradientSettled, flat.c_str(), remedy)};
  }
  const std::string theta =
      last <= kThetaFloor
          ? verdict_text("|Θ| = %.3g, below %g", last, kThetaFloor)
          : verdict_text("|Θ| = %.3g, %.0f times below the largest of the run (%.3g)", last,
                         largest / last, largest);
  return {
      C::converged,
      lbfgsb ? verdict_text("Converged: stopped by %s at k = %d with %s and gradient_norm = %.3g, "
                            "below %g.",
                            stop, K, theta.c_str(), r.gradient_norm, kGradientSettled)
             : verdict_text("Converged: stopped by %s at k = %d with %s.", stop, K, theta.c_str())};
}

void mark_time_limit(const SolverOptions& solver, SolveResult& r) {
  r.status = SolveStatus::time_limit;
  ConvergenceVerdict verdict = judge_convergence(solver, r);
  r.convergence = verdict.verdict;
  r.convergence_reason = std::move(verdict.reason);
}

}  // namespace otoc
