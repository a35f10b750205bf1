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

bool has_parameter(ProblemKind kind, Parameter p) {
  const bool opinion = model_of(kind) == ModelKind::opinion;
  switch (p) {
    case Parameter::gamma:
    case Parameter::o0: return opinion;
    case Parameter::u_max: return kind == ProblemKind::incentive;
    default: return true;
  }
}

double parameter_value(const ProblemSpec& s, Parameter p) {
  const Game& g = s.game;
  switch (p) {
    case Parameter::theta: return g.theta;
    case Parameter::epsilon: return g.epsilon;
    case Parameter::gamma: return g.gamma;
    case Parameter::A0_R: return g.A0.R;
    case Parameter::A0_S: return g.A0.S;
    case Parameter::A0_T: return g.A0.T;
    case Parameter::A0_P: return g.A0.P;
    case Parameter::A1_R: return g.A1.R;
    case Parameter::A1_S: return g.A1.S;
    case Parameter::A1_T: return g.A1.T;
    case Parameter::A1_P: return g.A1.P;
    case Parameter::C1: return s.C1;
    case Parameter::C2: return s.C2;
    case Parameter::x0: return s.initial.x;
    case Parameter::n0: return s.initial.n;
    case Parameter::o0: return s.initial.o;
    case Parameter::u_max: return s.u_max;
  }
  return 0;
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
