// The spec documents' tables (problem, simulation, regime request), the
// parsers that walk them and the JSON Schemas made from them.
#include "specs.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "fields.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/codec/sweep.hpp"

namespace otoc::codec {
namespace detail {
namespace {

// ------------------------------------------------------------------ tables

template <const auto& values>
const std::vector<std::string>& names_in(const Scope&) {
  return enum_names<values>();
}

bool opinion_only(const Scope& s) { return s.opinion(); }
bool incentive_only(const Scope& s) { return s.problem == ProblemKind::incentive; }

const std::vector<Field<Game>> kGameFields = {
    {.key = "A0",
     .kind = Kind::payoffs,
     .description = "Payoffs [R, S, T, P] of the game in a depleted environment (n = 0).",
     .required = true,
     .payoffs = [](Game& g) -> Payoffs& { return g.A0; }},
    {.key = "A1",
     .kind = Kind::payoffs,
     .description = "Payoffs [R, S, T, P] in a replete environment (n = 1). The paper assumes "
                    "R1 < T1 and S1 < P1 (defection dominant); other A1 are solved with a warning.",
     .payoffs = [](Game& g) -> Payoffs& { return g.A1; }},
    {.key = "theta",
     .kind = Kind::number,
     .description = "Ratio of the environment's enhancement to its degradation rate: "
                    "ndot = n(1-n)(-1 + (1+theta)x).",
     .number = [](Game& g) -> double& { return g.theta; }},
    {.key = "gamma",
     .kind = Kind::number,
     .description = "Rate at which public opinion follows the environment, odot = -gamma (o - n): "
                    "the opinion model's (a game model's spec takes it and ignores it).",
     .number = [](Game& g) -> double& { return g.gamma; }},
    {.key = "epsilon",
     .kind = Kind::number,
     .description = "Time scale of strategy change (Weitz et al. 2016): xdot carries 1/epsilon.",
     .number = [](Game& g) -> double& { return g.epsilon; }},
};

const std::vector<Field<InitialState>> kInitialFields = {
    {.key = "x",
     .kind = Kind::number,
     .description = "Fraction of cooperators at t = 0.",
     .required = true,
     .number = [](InitialState& s) -> double& { return s.x; }},
    {.key = "n",
     .kind = Kind::number,
     .description = "State of the environment (the resource) at t = 0.",
     .required = true,
     .number = [](InitialState& s) -> double& { return s.n; }},
    {.key = "o",
     .kind = Kind::number,
     .description = "Public opinion at t = 0: the opinion model's only.",
     .applies = opinion_only,
     .forbidden =
         [](const Scope& s) { return "the " + std::string(s.owner) + " has no opinion state o"; },
     .required = true,
     .number = [](InitialState& s) -> double& { return s.o; }},
};

// An initial guess's value or values: within the problem's control set.
// The incentive's [-u_max, u_max] depends on the spec's u_max, which a
// schema cannot follow: its bound is left to the description.
std::optional<Bound> guess_bound(const Scope& s) {
  if (!s.problem || *s.problem == ProblemKind::incentive) return std::nullopt;
  return control_bound(*s.problem, std::numeric_limits<double>::infinity());
}

const std::vector<Field<InitialGuess>> kGuessFields = {
    {.key = "type",
     .kind = Kind::choice,
     .description = "zero; constant (value); sign_feedback, the paper's u_max sgn(x - x_c) along "
                    "the closed loop it makes (incentive only); values (one per grid interval).",
     .required = true,
     .discriminator = true,
     .variant = [](const Scope& s) { return index_of(kGuessKinds, s.guess); },
     .names = names_in<kGuessKinds>},
    {.key = "value",
     .kind = Kind::number,
     .description = "The constant control, within the control set (incentive: |value| <= "
                    "control.u_max; awareness: >= 0).",
     .applies = [](const Scope& s) { return s.guess == GuessKind::constant; },
     .forbidden =
         [](const Scope&) {
           return std::string("only the \"constant\" initial guess takes a value");
         },
     .required = true,
     .number = [](InitialGuess& g) -> double& { return g.value; },
     .bound = guess_bound},
    {.key = "values",
     .kind = Kind::numbers,
     .description = "One control value per grid interval (horizon / solver.dt of them), each "
                    "within the control set (incentive: |u| <= control.u_max; awareness: >= 0).",
     .applies = [](const Scope& s) { return s.guess == GuessKind::values; },
     .forbidden =
         [](const Scope&) { return std::string("only the \"values\" initial guess takes values"); },
     .required = true,
     .numbers = [](InitialGuess& g) -> std::vector<double>& { return g.values; },
     .bound = guess_bound},
    {.key = "threshold",
     .kind = Kind::number,
     .description = "The switching level x_c of u_max sgn(x - x_c); default the interior fixed "
                    "point's 1/(1 + theta), as in the paper.",
     .applies = [](const Scope& s) { return s.guess == GuessKind::sign_feedback; },
     .forbidden =
         [](const Scope&) {
           return std::string("only the \"sign_feedback\" initial guess takes a threshold");
         },
     .optional_number = [](InitialGuess& g) -> std::optional<double>& { return g.threshold; }},
    {.key = "multipliers",
     .kind = Kind::numbers,
     .description =
         "With a floor (constraints): the augmented Lagrangian's first multiplier estimates, "
         "mu_j >= 0 per unit time at each state-grid point t = j dt/2, j = 0..2N (2N + 1 of "
         "them), e.g. a neighbouring solve's result.constraints.multipliers beside its u as "
         "values: a warm start. Default none (from 0).",
     .applies = [](const Scope& s) { return s.guess == GuessKind::values; },
     .forbidden =
         [](const Scope&) {
           return std::string("only the \"values\" initial guess takes multipliers");
         },
     .numbers = [](InitialGuess& g) -> std::vector<double>& { return g.multipliers; }},
    {.key = "penalty",
     .kind = Kind::number,
     .description =
         "With multipliers: the penalty weight the augmented Lagrangian starts from, e.g. the "
         "neighbouring solve's result.constraints.penalty. Default the cold start's, 100.",
     .applies = [](const Scope& s) { return s.guess == GuessKind::values; },
     .forbidden =
         [](const Scope&) {
           return std::string("only the \"values\" initial guess takes a penalty");
         },
     .optional_number = [](InitialGuess& g) -> std::optional<double>& { return g.penalty; }},
};

// Guesses are bounded and described at solver.initial_guess's pointer,
// which each of solver.starts shares.
const std::string kGuessPointer = "/solver/initial_guess";

void read_guess(Reader guess, InitialGuess& g, const Scope& outer) {
  const int kind = guess.choice("type", enum_names<kGuessKinds>(), true);
  if (kind >= 0) g.kind = kGuessKinds[kind];
  Scope scope = outer;
  scope.guess = g.kind;
  read_fields(guess, kGuessFields, g, scope);
  guess.finish();
}

json guess_schema(const Scope& outer) {
  json variants = json::array();
  json mapping = json::object();
  for (GuessKind k : kGuessKinds) {
    if (outer.problem && !takes_guess(*outer.problem, k)) continue;
    Scope scope = outer;
    scope.guess = k;
    scope.defaults = nullptr;
    json v = object_schema(kGuessFields, scope, kGuessPointer);
    v["title"] = std::string(name(k)) + " initial guess";
    variants.push_back(std::move(v));
  }
  // Each variant says its type by a const (OpenAPI's discriminator is for
  // variants by reference, not inline ones).
  return {{"oneOf", variants}};
}

// A part of a spec with its own table (its game, its initial state).
template <class Spec, class Part, Part Spec::*member, const std::vector<Field<Part>>& table>
void read_part(Reader& parent, const Field<Spec>& self, Spec& s, const Scope& scope) {
  Reader part = parent.object(self.key, self.required);
  read_fields(part, table, s.*member, scope);
  part.finish();
}
template <class Part, const std::vector<Field<Part>>& table>
json part_schema(const Scope& scope, const std::string& pointer) {
  return object_schema(table, scope, pointer);
}

// A spec's game and initial state: the model's, alike in every spec.
template <class Spec>
Field<Spec> game_field() {
  return {.key = "game",
          .kind = Kind::nested,
          .description = "The feedback-evolving game (SPEC section 1).",
          .required = true,
          .read = read_part<Spec, Game, &Spec::game, kGameFields>,
          .schema = part_schema<Game, kGameFields>};
}
template <class Spec>
Field<Spec> initial_field() {
  return {.key = "initial",
          .kind = Kind::nested,
          .description = "The state at t = 0, inside the open unit box.",
          .required = true,
          .read = read_part<Spec, InitialState, &Spec::initial, kInitialFields>,
          .schema = part_schema<InitialState, kInitialFields>};
}

std::string opinion_control_refusal(const Scope& s) {
  return s.problem == ProblemKind::propaganda
             ? "applies to the incentive problem only; propaganda controls are unbounded"
             : "applies to the incentive problem only; awareness controls are any u >= 0";
}

// objective.reward: {"type": "power", "p": p} or {"type": "log"}.
const std::vector<Field<Reward>> kRewardFields = {
    {.key = "type",
     .kind = Kind::choice,
     .description =
         "power: r(n) = n^p (p = 2 is the paper's n^2, p = 1 the mean resource, "
         "p < 1 concave); log: r(n) = log n, under which a collapse costs without bound.",
     .required = true,
     .discriminator = true,
     .variant = [](const Scope& s) { return index_of(kRewardKinds, s.reward); },
     .names = names_in<kRewardKinds>},
    {.key = "p",
     .kind = Kind::number,
     .description = "The power p > 0 of r(n) = n^p.",
     .applies = [](const Scope& s) { return s.reward == RewardKind::power; },
     .forbidden = [](const Scope&) { return std::string("only the \"power\" reward takes p"); },
     .number = [](Reward& r) -> double& { return r.p; }},
};

void read_reward(Reader& objective, const Field<ProblemSpec>&, ProblemSpec& s, const Scope& outer) {
  Reader reward = objective.object("reward");
  if (!reward.present()) return;
  const int kind = reward.choice("type", enum_names<kRewardKinds>(), true);
  if (kind >= 0) s.reward.kind = kRewardKinds[kind];
  Scope scope = outer;
  scope.reward = s.reward.kind;
  read_fields(reward, kRewardFields, s.reward, scope);
  reward.finish();
}

json reward_schema(const Scope& outer, const std::string& pointer) {
  json variants = json::array();
  for (RewardKind k : kRewardKinds) {
    Scope scope = outer;
    scope.reward = k;
    json v = object_schema(kRewardFields, scope, pointer);
    v["title"] = std::string(name(k)) + " reward";
    variants.push_back(std::move(v));
  }
  return {{"oneOf", variants}};
}

const std::vector<Field<ProblemSpec>> kObjectiveFields = {
    {.key = "C1",
     .kind = Kind::number,
     .description = "Weight of the environment's term r(n) (default n^2) in the running reward L.",
     .number = [](ProblemSpec& s) -> double& { return s.C1; }},
    {.key = "C2",
     .kind = Kind::number,
     .description = "Weight of the control's cost u^2 in L. The incentive's default 0 makes the "
                    "control bang-bang; the opinion problems need C2 > 0.",
     .number = [](ProblemSpec& s) -> double& { return s.C2; }},
    {.key = "reward",
     .kind = Kind::nested,
     .description = "The running reward's form r(n) (SPEC section 8): {\"type\": \"power\", "
                    "\"p\": 2} (the default, the paper's n^2) or {\"type\": \"log\"}.",
     .read = read_reward,
     .schema = reward_schema},
    {.key = "discount",
     .kind = Kind::number,
     .description = "A rate rho >= 0: the running term weighted by exp(-rho t); 0 the paper's.",
     .number = [](ProblemSpec& s) -> double& { return s.discount; }},
    {.key = "terminal",
     .kind = Kind::number,
     .description = "A weight K on the resource at the horizon: J gains K n(T), so the "
                    "horizon's end is not a license to deplete; 0 the paper's.",
     .number = [](ProblemSpec& s) -> double& { return s.terminal; }},
};

// constraints: {"n_min": a | "max", "x_min": b}, a floor under the state.
void read_constraints(Reader& root, const Field<ProblemSpec>&, ProblemSpec& s, const Scope&) {
  Reader c = root.object("constraints");
  if (!c.present()) return;
  Constraints f;
  if (const json* v = c.field("n_min")) {
    if (v->is_string() && v->get<std::string>() == "max") {
      f.n_min_max = true;
    } else if (v->is_number()) {
      f.n_min = v->get<double>();
    } else {
      c.error(c.child("n_min"), "must be a number in the open interval (0, 1), or \"max\"");
    }
  } else {
    c.error(c.child("n_min"), "is required");
  }
  if (c.has("x_min")) {
    double x = 0;
    c.number("x_min", x);
    f.x_min = x;
  }
  c.finish();
  s.constraints = f;
}

json constraints_schema(const Scope& scope, const std::string& pointer) {
  json n_min = {{"oneOf", {{{"type", "number"}}, {{"const", "max"}}}},
                {"description",
                 "The floor: n(t) >= n_min at every point of the state grid (the RK4 half-grid), "
                 "or \"max\" for the highest floor any admissible control holds."}};
  if (const Bound* b = scope.bound(pointer + "/n_min")) n_min["oneOf"][0].update(bound_schema(*b));
  json x_min = {{"type", "number"}, {"description", "An optional floor on x, at the same points."}};
  if (const Bound* b = scope.bound(pointer + "/x_min")) x_min.update(bound_schema(*b));
  return {{"type", "object"},
          {"properties", {{"n_min", n_min}, {"x_min", x_min}}},
          {"required", {"n_min"}},
          {"additionalProperties", false}};
}

const std::vector<Field<ProblemSpec>> kControlFields = {
    {.key = "u_max",
     .kind = Kind::number,
     .description = "The incentive's control set is [-u_max, u_max].",
     .applies = incentive_only,
     .forbidden = opinion_control_refusal,
     .number = [](ProblemSpec& s) -> double& { return s.u_max; }},
    {.key = "target",
     .kind = Kind::choice,
     .description = "The payoff entry the incentive shifts (SPEC section 2.1); R0 is the paper's.",
     .applies = incentive_only,
     .forbidden = opinion_control_refusal,
     .names = names_in<kPayoffEntries>,
     .choose = [](ProblemSpec& s, int i) { s.target = kPayoffEntries[i]; }},
};

const std::vector<Field<ProblemSpec>> kLbfgsbFields = {
    {.key = "memory",
     .kind = Kind::integer,
     .description = "Corrections kept for the inverse Hessian.",
     .integer = [](ProblemSpec& s) -> int& { return s.solver.lbfgsb.memory; }},
    {.key = "gradient_tolerance",
     .kind = Kind::number,
     .description = "Stop (status tolerance) when the result's gradient_norm, the projected "
                    "gradient's max-norm per unit time, falls to it.",
     .number = [](ProblemSpec& s) -> double& { return s.solver.lbfgsb.gradient_tolerance; }},
    {.key = "f_tolerance",
     .kind = Kind::number,
     .description = "Stop (status tolerance) when an iteration raises J by at most this times "
                    "max(1, |J|).",
     .number = [](ProblemSpec& s) -> double& { return s.solver.lbfgsb.f_tolerance; }},
    {.key = "max_evaluations",
     .kind = Kind::integer,
     .description = "Forward passes allowed, each with its exact gradient; running out stops "
                    "with status iterations.",
     .integer = [](ProblemSpec& s) -> int& { return s.solver.lbfgsb.max_evaluations; }},
};

void read_starts(Reader& solver, const Field<ProblemSpec>&, ProblemSpec& s, const Scope& scope) {
  const json* starts = solver.field("starts");
  if (!starts) return;
  const std::string ptr = solver.child("starts");
  if (!starts->is_array() || starts->empty()) {
    solver.error(ptr, "must be a non-empty array of initial guesses");
  } else if (solver.has("initial_guess")) {
    solver.error(ptr, "give either initial_guess or starts, not both");
  } else if (starts->size() > kMaxStarts) {
    solver.error(ptr, "may hold at most " + std::to_string(kMaxStarts) + " initial guesses");
  } else {
    s.solver.starts.resize(starts->size());
    for (std::size_t i = 0; i < starts->size(); ++i) {
      const json& item = (*starts)[i];
      const std::string item_ptr = ptr + "/" + std::to_string(i);
      if (!item.is_object()) {
        solver.error(item_ptr, "must be a JSON object (an initial guess)");
        continue;
      }
      read_guess(solver.nested(&item, item_ptr), s.solver.starts[i], scope);
    }
  }
}

const std::vector<Field<ProblemSpec>> kSolverFields = {
    {.key = "iterations",
     .kind = Kind::integer,
     .description = "Iterations K: of Algorithm 1 (hill_climb), or of L-BFGS-B (lbfgsb).",
     .integer = [](ProblemSpec& s) -> int& { return s.solver.iterations; }},
    {.key = "dt",
     .kind = Kind::number,
     .description = "Step of the control grid t_i = i dt (zero-order hold); states are "
                    "integrated by RK4 at dt/2, the costate at dt.",
     .number = [](ProblemSpec& s) -> double& { return s.solver.dt; }},
    {.key = "alpha",
     .kind = Kind::number,
     .description = "Armijo parameter of hill_climb's line search.",
     .number = [](ProblemSpec& s) -> double& { return s.solver.alpha; }},
    {.key = "beta",
     .kind = Kind::number,
     .description = "Step factor of hill_climb's line search: steps beta^l, l = 0, 1, ...",
     .number = [](ProblemSpec& s) -> double& { return s.solver.beta; }},
    {.key = "theta_tolerance",
     .kind = Kind::number,
     .description = "Stop (status tolerance) when |Theta| falls to it; 0 never does. Both methods.",
     .number = [](ProblemSpec& s) -> double& { return s.solver.theta_tolerance; }},
    {.key = "max_backtracks",
     .kind = Kind::integer,
     .description = "Trials l of hill_climb's line search before it stops with "
                    "line_search_stalled.",
     .integer = [](ProblemSpec& s) -> int& { return s.solver.max_backtracks; }},
    {.key = "coordinates",
     .kind = Kind::choice,
     .description = "What is integrated: x and n (plain, the paper's scheme), their logits "
                    "(logit, which never round onto a corner), or auto: plain, solved anew in "
                    "logit when a trajectory comes within 1e-13 of a corner.",
     .names = names_in<kCoordinateKinds>,
     .choose = [](ProblemSpec& s, int i) { s.solver.coordinates = kCoordinateKinds[i]; }},
    {.key = "initial_guess",
     .kind = Kind::nested,
     .description = "The control u_0 the solve starts from.",
     .read =
         [](Reader& solver, const Field<ProblemSpec>&, ProblemSpec& s, const Scope& scope) {
           Reader guess = solver.object("initial_guess");
           if (guess.present()) read_guess(guess, s.solver.initial_guess, scope);
         },
     .schema = [](const Scope& s, const std::string&) { return guess_schema(s); }},
    {.key = "method",
     .kind = Kind::choice,
     .description = "hill_climb: the paper's Algorithm 1. lbfgsb: L-BFGS-B (LBFGSpp) on the "
                    "exact gradient of the discretised J, bounded by the control set.",
     .names = names_in<kSolverMethods>,
     .choose = [](ProblemSpec& s, int i) { s.solver.method = kSolverMethods[i]; }},
    {.key = "lbfgsb",
     .kind = Kind::object,
     .description = "Settings of method lbfgsb (taken, and ignored, with hill_climb).",
     .fields = &kLbfgsbFields},
    {.key = "starts",
     .kind = Kind::nested,
     .description = "Multi-start, in place of initial_guess: each guess solved, threads at a "
                    "time; the largest J is returned (ties: the lowest index) with every start's "
                    "outcome in the result's starts.",
     .excludes = "initial_guess",
     .read = read_starts,
     .schema = [](const Scope& s, const std::string&) -> json {
       return {{"type", "array"},
               {"minItems", 1},
               {"maxItems", kMaxStarts},
               {"items", guess_schema(s)}};
     }},
    {.key = "threads",
     .kind = Kind::integer,
     .description = "Starts solved at once (0: one per hardware thread); the result does not "
                    "depend on it.",
     .integer = [](ProblemSpec& s) -> int& { return s.solver.threads; }},
    {.key = "sensitivities",
     .kind = Kind::nested,
     .description = "Also return dJ/dp for every model parameter p (the result's sensitivities "
                    "and sensitivities_of), by one more reverse sweep of the discrete adjoint.",
     .read =
         [](Reader& solver, const Field<ProblemSpec>&, ProblemSpec& s, const Scope&) {
           const json* v = solver.field("sensitivities");
           if (!v) return;
           if (!v->is_boolean())
             return solver.error(solver.child("sensitivities"), "must be true or false");
           s.solver.sensitivities = v->get<bool>();
         },
     .schema = [](const Scope&, const std::string&) -> json {
       return {{"type", "boolean"}, {"default", false}};
     }},
};

const std::vector<Field<ProblemSpec>> kProblemFields = {
    {.key = "problem",
     .kind = Kind::choice,
     .description = "The control problem (SPEC section 2): incentive acts on the game model "
                    "(x, n); propaganda and awareness on the opinion model (x, n, o).",
     .required = true,
     .discriminator = true,
     .variant = [](const Scope& s) { return index_of(kProblemKinds, *s.problem); },
     .names = names_in<kProblemKinds>},
    game_field<ProblemSpec>(),
    initial_field<ProblemSpec>(),
    {.key = "horizon",
     .kind = Kind::number,
     .description = "The horizon T: a whole multiple of solver.dt, of at most 1000000 grid "
                    "intervals.",
     .number = [](ProblemSpec& s) -> double& { return s.horizon; }},
    {.key = "objective",
     .kind = Kind::object,
     .description = "The running reward L: C1 n^2 - C2 u^2 (incentive), (C1 n^2 - C2 u^2) / 2 "
                    "(propaganda, awareness); J is its integral over [0, T].",
     .fields = &kObjectiveFields},
    {.key = "control",
     .kind = Kind::object,
     .description = "The incentive's control set and the payoff it shifts; the opinion problems "
                    "take none (propaganda controls are unbounded, awareness controls u >= 0).",
     .fields = &kControlFields},
    {.key = "solver",
     .kind = Kind::object,
     .description = "How the problem is solved; every field has a default.",
     .fields = &kSolverFields},
    {.key = "after_horizon",
     .kind = Kind::number,
     .description = "The uncontrolled continuation after T shown in the result's after: 0 for "
                    "none, else a whole multiple of solver.dt.",
     .number = [](ProblemSpec& s) -> double& { return s.after_horizon; }},
    {.key = "constraints",
     .kind = Kind::nested,
     .description = "A resource floor (SPEC section 8), solved by an augmented Lagrangian on "
                    "lbfgsb's exact gradient; without it, the paper's unconstrained problem.",
     .read = read_constraints,
     .schema = constraints_schema},
};

const std::vector<Field<FixedControl>> kFixedControlFields = {
    {.key = "problem",
     .kind = Kind::choice,
     .description = "The problem whose control this is, which says how it enters the dynamics: "
                    "incentive (the game model), propaganda or awareness (the opinion model).",
     .required = true,
     .discriminator = true,
     .variant = [](const Scope& s) { return index_of(kProblemKinds, s.control); },
     .names = names_in<kProblemKinds>},
    {.key = "target",
     .kind = Kind::choice,
     .description = "The payoff entry an incentive control shifts.",
     .applies = [](const Scope& s) { return s.control == ProblemKind::incentive; },
     .forbidden = [](const Scope&) { return std::string("applies to incentive controls only"); },
     .names = names_in<kPayoffEntries>,
     .choose = [](FixedControl& c, int i) { c.target = kPayoffEntries[i]; }},
    {.key = "values",
     .kind = Kind::numbers,
     .description = "One control value per grid interval (horizon / dt of them); awareness "
                    "controls are >= 0.",
     .required = true,
     .numbers = [](FixedControl& c) -> std::vector<double>& { return c.values; },
     .bound = [](const Scope& s) -> std::optional<Bound> {
       return control_bound(s.control, std::numeric_limits<double>::infinity());
     }},
};

void read_fixed_control(Reader& root, const Field<SimulationSpec>&, SimulationSpec& s,
                        const Scope& outer) {
  Reader control = root.object("control");
  if (control.present()) {
    FixedControl fc;
    if (int p = control.choice("problem", enum_names<kProblemKinds>(), true); p >= 0)
      fc.problem = kProblemKinds[p];
    Scope scope = outer;
    scope.control = fc.problem;
    read_fields(control, kFixedControlFields, fc, scope);
    s.control = std::move(fc);
  }
  control.finish();
}

json fixed_control_schema(const Scope& outer) {
  json variants = json::array();
  for (ProblemKind p : kProblemKinds) {
    if (model_of(p) != outer.model) continue;
    Scope scope = outer;
    scope.control = p;
    variants.push_back(object_schema(kFixedControlFields, scope, "/control"));
  }
  if (variants.size() == 1) return variants[0];
  return {{"oneOf", variants}};
}

const std::vector<Field<SimulationSpec>> kSimulationFields = {
    {.key = "model",
     .kind = Kind::choice,
     .description = "The model simulated: the feedback-evolving game (x, n) or the opinion model "
                    "(x, n, o).",
     .required = true,
     .discriminator = true,
     .variant = [](const Scope& s) { return index_of(kModelKinds, s.model); },
     .names = names_in<kModelKinds>},
    game_field<SimulationSpec>(),
    initial_field<SimulationSpec>(),
    {.key = "horizon",
     .kind = Kind::number,
     .description = "The time simulated: a whole multiple of dt, of at most 1000000 grid "
                    "intervals.",
     .number = [](SimulationSpec& s) -> double& { return s.horizon; }},
    {.key = "dt",
     .kind = Kind::number,
     .description = "Step of the grid t_i = i dt; states are integrated by RK4 at dt/2, as in a "
                    "solve.",
     .number = [](SimulationSpec& s) -> double& { return s.dt; }},
    {.key = "control",
     .kind = Kind::nested,
     .description = "A fixed control, entering the dynamics as in the named problem; "
                    "uncontrolled without it.",
     .read = read_fixed_control,
     .schema = [](const Scope& s, const std::string&) { return fixed_control_schema(s); }},
};

struct RegimeRequest {
  Game game;
};

const std::vector<Field<RegimeRequest>> kRegimeFields = {
    {.key = "game",
     .kind = Kind::nested,
     .description = "The game to classify (gamma is checked as the opinion model's).",
     .required = true,
     .read = read_part<RegimeRequest, Game, &RegimeRequest::game, kGameFields>,
     .schema = part_schema<Game, kGameFields>},
};

const char* owner(ProblemKind p) {
  return model_of(p) == ModelKind::opinion ? "opinion model" : "incentive problem (game model)";
}
const char* owner(ModelKind m) { return m == ModelKind::opinion ? "opinion model" : "game model"; }

// Range errors from the core are reported unless the same field already has
// a type error (whose default value would otherwise be blamed twice).
void merge_and_throw(std::vector<FieldError> parse_errors, std::vector<FieldError> range_errors) {
  for (auto& e : range_errors) {
    const bool shadowed = std::any_of(parse_errors.begin(), parse_errors.end(), [&](const auto& p) {
      return e.pointer.rfind(p.pointer, 0) == 0 || p.pointer.rfind(e.pointer, 0) == 0;
    });
    if (!shadowed) parse_errors.push_back(std::move(e));
  }
  if (!parse_errors.empty()) throw InvalidSpec(std::move(parse_errors));
}

ProblemSpec parse_problem_spec(const json& doc) {
  std::vector<FieldError> errors;
  Reader root(&doc, "", errors);
  if (!root.present()) throw InvalidSpec(std::move(errors));
  const int problem = root.choice("problem", enum_names<kProblemKinds>(), true);
  if (problem < 0) throw InvalidSpec(std::move(errors));  // every default depends on it
  ProblemSpec s = default_spec(kProblemKinds[problem]);
  Scope scope{.problem = s.problem, .model = model_of(s.problem), .owner = owner(s.problem)};
  read_fields(root, kProblemFields, s, scope);
  root.finish();
  merge_and_throw(std::move(errors), validate(s));
  return s;
}

SimulationSpec parse_simulation_spec(const json& doc) {
  std::vector<FieldError> errors;
  SimulationSpec s;
  Reader root(&doc, "", errors);
  if (!root.present()) throw InvalidSpec(std::move(errors));
  const int model = root.choice("model", enum_names<kModelKinds>(), true);
  if (model < 0) throw InvalidSpec(std::move(errors));
  s.model = kModelKinds[model];
  Scope scope{.problem = {}, .model = s.model, .owner = owner(s.model)};
  read_fields(root, kSimulationFields, s, scope);
  root.finish();
  merge_and_throw(std::move(errors), validate(s));
  return s;
}

// An error in the spec a preset and its overrides make, as the member of the
// request that caused it: the override that set the field (or removed it, or
// set what holds it), else the overrides as a whole, naming the preset's field.
FieldError blame_overrides(const json& request, const FieldError& e) {
  const json* at = request.contains("overrides") ? &request["overrides"] : nullptr;
  const json::json_pointer pointer(e.pointer);
  std::vector<std::string> tokens;
  for (json::json_pointer p = pointer; !p.empty(); p = p.parent_pointer())
    tokens.insert(tokens.begin(), p.back());
  for (const std::string& t : tokens) {
    if (!at) break;
    if (at->is_object() && at->contains(t)) {
      at = &(*at)[t];
    } else if (at->is_array() && !t.empty() &&
               std::all_of(t.begin(), t.end(), [](char c) { return c >= '0' && c <= '9'; }) &&
               std::stoull(t) < at->size()) {
      at = &(*at)[std::stoull(t)];
    } else {
      at = nullptr;
    }
  }
  if (at && !tokens.empty()) return {"/overrides" + e.pointer, e.message};
  return {"/overrides", "the preset's " + (e.pointer.empty() ? "spec" : e.pointer) + " " +
                            e.message + " (with these overrides)"};
}

Game parse_regime_game(const json& doc) {
  std::vector<FieldError> errors;
  RegimeRequest request;
  Reader root(&doc, "", errors);
  if (!root.present()) throw InvalidSpec(std::move(errors));
  const Scope scope{.problem = {}, .model = ModelKind::opinion, .owner = owner(ModelKind::opinion)};
  read_fields(root, kRegimeFields, request, scope);
  root.finish();
  merge_and_throw(std::move(errors), validate(request.game));
  return request.game;
}

template <class Parse>
auto parse_request(const json& doc, const char* kind, Parse parse) {
  if (!doc.is_object() || !doc.contains("preset")) return parse(doc);
  const json spec = expand_preset(doc, kind);
  try {
    return parse(spec);
  } catch (const InvalidSpec& e) {
    std::vector<FieldError> errors;
    for (const FieldError& f : e.errors()) errors.push_back(blame_overrides(doc, f));
    throw InvalidSpec(std::move(errors));
  }
}

}  // namespace

// ------------------------------------------------------------------ schemas

json bound_schema(const Bound& b) {
  // Whole numbers as integers: "minimum": 0, not 0.0.
  auto number = [](double v) {
    return v == std::floor(v) && std::abs(v) < 9007199254740992.0 ? json(static_cast<long long>(v))
                                                                  : json(v);
  };
  json s = json::object();
  if (std::isfinite(b.min)) s[b.exclusive_min ? "exclusiveMinimum" : "minimum"] = number(b.min);
  if (std::isfinite(b.max)) s[b.exclusive_max ? "exclusiveMaximum" : "maximum"] = number(b.max);
  return s;
}

json problem_spec_schema(ProblemKind kind) {
  json defaults = to_json(default_spec(kind));
  // The objective's defaults that to_json leaves out (the paper's terms).
  defaults["objective"]["reward"] = {{"type", "power"}, {"p", 2}};
  defaults["objective"]["discount"] = 0;
  defaults["objective"]["terminal"] = 0;
  Scope scope{
      .problem = kind, .model = model_of(kind), .owner = owner(kind), .defaults = &defaults};
  json s = object_schema(kProblemFields, scope, "");
  s["title"] = std::string(name(kind)) + " problem spec";
  return s;
}

json simulation_spec_schema(ModelKind model) {
  SimulationSpec d;
  d.model = model;
  const json defaults = to_json(d);
  Scope scope{.problem = {}, .model = model, .owner = owner(model), .defaults = &defaults};
  json s = object_schema(kSimulationFields, scope, "");
  s["title"] = std::string(name(model)) + " model simulation spec";
  return s;
}

json regime_game_schema() {
  const json defaults = {{"game", to_json(SimulationSpec{})["game"]}};
  Scope scope{.problem = {},
              .model = ModelKind::opinion,
              .owner = owner(ModelKind::opinion),
              .defaults = &defaults};
  return object_schema(kRegimeFields, scope, "");
}

json any_guess_schema() { return guess_schema(Scope{}); }

std::vector<std::string> required_pointers(ProblemKind kind) {
  std::vector<std::string> out;
  auto walk = [&out](auto& self, const json& s, const std::string& pointer) -> void {
    for (const auto& key : s.value("required", json::array())) {
      const json& field = s["properties"][key.get<std::string>()];
      const std::string at = pointer + "/" + pointer_token(key.get<std::string>());
      const bool partly = field.contains("properties") && field.contains("required") &&
                          field["required"].size() < field["properties"].size();
      if (partly)
        self(self, field, at);
      else
        out.push_back(at);
    }
  };
  walk(walk, problem_spec_schema(kind), "");
  return out;
}

}  // namespace detail

ProblemSpec parse_problem(const json& doc) {
  return detail::parse_request(doc, "solve", detail::parse_problem_spec);
}

SimulationSpec parse_simulation(const json& doc) {
  return detail::parse_request(doc, "simulate", detail::parse_simulation_spec);
}

Game parse_regime(const json& doc) {
  if (doc.is_object() && doc.contains("preset")) {
    const Preset* p =
        doc["preset"].is_string() ? find_preset(doc["preset"].get<std::string>()) : nullptr;
    if (p && p->kind == "simulate") return parse_simulation(doc).game;
    return parse_problem(doc).game;  // a solve preset, or the error naming /preset
  }
  if (doc.is_object() && doc.contains("problem")) return parse_problem(doc).game;
  if (doc.is_object() && doc.contains("model")) return parse_simulation(doc).game;
  return detail::parse_regime_game(doc);
}

}  // namespace otoc::codec
