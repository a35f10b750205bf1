#include "otoc/spec.hpp"

#include <cmath>

namespace otoc {

ProblemSpec default_spec(ProblemKind problem) {
  ProblemSpec s;
  s.problem = problem;
  const bool opinion = model_of(problem) == ModelKind::opinion;
  s.horizon = opinion ? 50 : 100;
  s.C2 = opinion ? 1 : 0;
  return s;
}

long grid_intervals(double horizon, double dt) {
  if (!(horizon > 0) || !(dt > 0) || !std::isfinite(horizon / dt)) return -1;
  const double ratio = horizon / dt;
  if (ratio > 1e12) return -1;
  const double N = std::round(ratio);
  // Accept the rounding error of a decimal dt (100 / 0.01 = 10000.000000000002).
  if (N < 1 || std::abs(N - ratio) > 1e-9 * std::max(1.0, ratio)) return -1;
  return static_cast<long>(N);
}

const char* name(ProblemKind p) {
  switch (p) {
    case ProblemKind::incentive: return "incentive";
    case ProblemKind::propaganda: return "propaganda";
    case ProblemKind::awareness: return "awareness";
  }
  return "?";
}
const char* name(ModelKind m) { return m == ModelKind::game ? "game" : "opinion"; }
const char* name(PayoffEntry e) {
  static const char* const names[] = {"R0", "S0", "T0", "P0", "R1", "S1", "T1", "P1"};
  return names[static_cast<int>(e)];
}
const char* name(Coordinates c) {
  switch (c) {
    case Coordinates::automatic: return "auto";
    case Coordinates::plain: return "plain";
    case Coordinates::logit: return "logit";
  }
  return "?";
}
const char* name(SolverMethod m) {
  switch (m) {
    case SolverMethod::hill_climb: return "hill_climb";
    case SolverMethod::lbfgsb: return "lbfgsb";
  }
  return "?";
}
const char* name(RewardKind r) { return r == RewardKind::power ? "power" : "log"; }
const char* name(GuessKind g) {
  switch (g) {
    case GuessKind::zero: return "zero";
    case GuessKind::constant: return "constant";
    case GuessKind::sign_feedback: return "sign_feedback";
    case GuessKind::values: return "values";
  }
  return "?";
}

}  // namespace otoc
