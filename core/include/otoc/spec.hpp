// Problem and simulation specifications: plain data, the C++ form of SPEC §5.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace otoc {

// A 2x2 game [[R, S], [T, P]] written as the array [R, S, T, P].
struct Payoffs {
  double R = 0, S = 0, T = 0, P = 0;
};

struct Game {
  Payoffs A0;
  Payoffs A1{3, 1, 6, 2};
  double theta = 0.5;    // ratio of enhancement to degradation rates
  double gamma = 0.5;    // opinion relaxation rate (opinion model only)
  double epsilon = 1.0;  // strategy time scale of Weitz et al. 2016
};

struct InitialState {
  double x = 0.5, n = 0.5, o = 0.5;  // o only used by the opinion model
};

enum class ProblemKind { incentive, propaganda, awareness };
// Every value of each enum, for code that visits each or lists their names
// (the codec's parser and schemas): extend them with the enums.
inline constexpr ProblemKind kProblemKinds[] = {ProblemKind::incentive, ProblemKind::propaganda,
                                                ProblemKind::awareness};
enum class ModelKind { game, opinion };
inline constexpr ModelKind kModelKinds[] = {ModelKind::game, ModelKind::opinion};
// Which payoff entry the incentive control shifts (SPEC §2.1 generalisation).
enum class PayoffEntry { R0, S0, T0, P0, R1, S1, T1, P1 };
inline constexpr PayoffEntry kPayoffEntries[] = {PayoffEntry::R0, PayoffEntry::S0, PayoffEntry::T0,
                                                 PayoffEntry::P0, PayoffEntry::R1, PayoffEntry::S1,
                                                 PayoffEntry::T1, PayoffEntry::P1};
enum class GuessKind { zero, constant, sign_feedback, values };
inline constexpr GuessKind kGuessKinds[] = {GuessKind::zero, GuessKind::constant,
                                            GuessKind::sign_feedback, GuessKind::values};
// What the solver integrates: x and n themselves (the paper's scheme), or
// their logits, which never round onto a corner; auto starts plain and redoes
// the solve in logit when a trajectory comes within 1e-13 of a corner (1e-8
// for lbfgsb, whose tests need more of J's digits: docs/solvers.md).
enum class Coordinates { automatic, plain, logit };
inline constexpr Coordinates kCoordinateKinds[] = {Coordinates::automatic, Coordinates::plain,
                                                   Coordinates::logit};
// How a solve climbs: the paper's Algorithm 1, or L-BFGS-B (LBFGSpp's
// compact matrix and Cauchy point) on the exact gradient of the discretised J.
enum class SolverMethod { hill_climb, lbfgsb };
inline constexpr SolverMethod kSolverMethods[] = {SolverMethod::hill_climb, SolverMethod::lbfgsb};

// The running reward's form r(n) (SPEC §8): n^p, or log n.
enum class RewardKind { power, log };
inline constexpr RewardKind kRewardKinds[] = {RewardKind::power, RewardKind::log};

// The model parameters a result's sensitivities are taken with respect to
// (SolveResult::sensitivities): the game's theta, epsilon, gamma (opinion
// problems) and payoff entries A0 = [R, S, T, P] and A1, the objective's C1
// and C2, the initial state, and the incentive's bound u_max.
enum class Parameter {
  theta,
  epsilon,
  gamma,
  A0_R,
  A0_S,
  A0_T,
  A0_P,
  A1_R,
  A1_S,
  A1_T,
  A1_P,
  C1,
  C2,
  x0,
  n0,
  o0,
  u_max
};
inline constexpr Parameter kParameters[] = {
    Parameter::theta, Parameter::epsilon, Parameter::gamma, Parameter::A0_R, Parameter::A0_S,
    Parameter::A0_T,  Parameter::A0_P,    Parameter::A1_R,  Parameter::A1_S, Parameter::A1_T,
    Parameter::A1_P,  Parameter::C1,      Parameter::C2,    Parameter::x0,   Parameter::n0,
    Parameter::o0,    Parameter::u_max};
// Whether a problem of this kind has the parameter (gamma and o0: the opinion
// problems; u_max: the incentive).
bool has_parameter(ProblemKind, Parameter);
struct ProblemSpec;
// The parameter's value in a spec.
double parameter_value(const ProblemSpec&, Parameter);

inline ModelKind model_of(ProblemKind p) {
  return p == ProblemKind::incentive ? ModelKind::game : ModelKind::opinion;
}

struct InitialGuess {
  GuessKind kind = GuessKind::zero;
  double value = 0;            // kind == constant
  std::vector<double> values;  // kind == values: one per grid interval
  // kind == sign_feedback: the switching level x_c of u_max sgn(x - x_c);
  // none means the interior fixed point's 1/(1+theta), as in the paper.
  std::optional<double> threshold;
  // kind == values with a floor: a warm start of the augmented Lagrangian,
  // its first multiplier estimates mu_j >= 0 on the state grid t = j dt/2,
  // j = 0..2N (a neighbour's result.constraints.multipliers). Empty: from 0.
  std::vector<double> multipliers;
  // With multipliers: the penalty weight the rounds start from (a
  // neighbour's result.constraints.penalty); none: the cold start's.
  std::optional<double> penalty;
};

// Settings of method lbfgsb (ignored by hill_climb). The bounds are the
// problem's control set: [-u_max, u_max] (incentive), none (propaganda,
// passed to L-BFGS-B as +-infinity), u >= 0 (awareness).
struct LbfgsbOptions {
  int memory = 10;  // corrections kept for the inverse Hessian
  // Stop (status tolerance) when the max-norm of the projected gradient per
  // unit time, result.gradient_norm, falls to this; comparable with dH/du.
  double gradient_tolerance = 1e-8;
  // Stop (status tolerance) when an iteration raises J by at most this times max(1, |J|).
  double f_tolerance = 1e-13;
  // Forward passes (each with its exact gradient) allowed; running out stops
  // with status iterations, like the iteration budget.
  int max_evaluations = 5000;
};

struct SolverOptions {
  int iterations = 40;
  double dt = 0.01;
  double alpha = 0.5;
  double beta = 0.5;
  double theta_tolerance = 0;
  int max_backtracks = 50;
  Coordinates coordinates = Coordinates::automatic;
  InitialGuess initial_guess;
  SolverMethod method = SolverMethod::hill_climb;
  LbfgsbOptions lbfgsb;
  // Multi-start: when not empty, each of these is solved in place of
  // initial_guess and the one with the largest J is returned (ties: the
  // lowest index), with every start's outcome listed.
  std::vector<InitialGuess> starts;
  int threads = 0;  // starts solved at once; 0 = one per hardware thread
  // Also return dJ/dp for every model parameter p (SolveResult::sensitivities),
  // by one more reverse sweep along the returned control's pass.
  bool sensitivities = false;
};

// The running reward r(n) of L = w(t) (C1 r(n) - C2 u^2) (halved for the
// opinion problems): n^p (p = 2 is the paper's n^2), or log n.
struct Reward {
  RewardKind kind = RewardKind::power;
  double p = 2;  // kind == power
};

// A floor under the state (SPEC §8): n(t) >= n_min, and optionally x(t) >=
// x_min, at every point of the state grid (the RK4 half-grid t = j dt/2, j =
// 0..2N). n_min_max asks instead for the highest floor on n any admissible
// control holds (the max-min problem); n_min is then unused.
struct Constraints {
  double n_min = 0;
  bool n_min_max = false;
  std::optional<double> x_min;
};

struct ProblemSpec {
  ProblemKind problem = ProblemKind::incentive;
  Game game;
  InitialState initial;
  double horizon = 100;
  double C1 = 1;
  double C2 = 0;  // incentive default 0 (bang-bang); opinion problems need > 0
  Reward reward;
  double discount = 0;  // rho: the running term weighted by exp(-rho t)
  double terminal = 0;  // K: J gains K n(T_f)
  double u_max = 1;     // incentive only
  PayoffEntry target = PayoffEntry::R0;
  SolverOptions solver;
  double after_horizon = 0;
  std::optional<Constraints> constraints;  // none: the paper's unconstrained problem
};

// A fixed control applied during a simulation, entering as in the named problem.
struct FixedControl {
  ProblemKind problem = ProblemKind::incentive;
  PayoffEntry target = PayoffEntry::R0;  // incentive only
  std::vector<double> values;            // one per grid interval
};

struct SimulationSpec {
  ModelKind model = ModelKind::game;
  Game game;
  InitialState initial;
  double horizon = 300;
  double dt = 0.01;
  std::optional<FixedControl> control;
};

// A problem's defaults, one place for every front end: the paper's settings of
// section 6 (opinion problems: horizon 50 and C2 = 1; incentive: horizon 100
// and C2 = 0). game.A0 and initial have no meaningful default and are required
// in a spec; here they hold zeros and the struct defaults.
ProblemSpec default_spec(ProblemKind);

// The time grid of a valid spec: t_i = i*dt for i = 0..intervals, and for a
// solve's after-horizon continuation after_intervals more steps of dt. It is
// resolved once, by validated_grid() (otoc/validate.hpp), and carried by
// everything that integrates, as acados carries its ocp_nlp_dims.
struct Grid {
  double dt = 0;
  long intervals = 0;        // N = horizon / dt
  long after_intervals = 0;  // N_after = after_horizon / dt; 0 for none
};

// Number of grid intervals of a horizon, or -1 when horizon is not a multiple of dt.
long grid_intervals(double horizon, double dt);

// Names as they appear in the JSON contract.
const char* name(ProblemKind);
const char* name(ModelKind);
const char* name(PayoffEntry);
const char* name(GuessKind);
const char* name(Coordinates);
const char* name(SolverMethod);
const char* name(RewardKind);

}  // namespace otoc
