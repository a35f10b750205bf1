// The documents a solve, a simulation and a classification give, written
// from their member tables (members.hpp), and the schemas of those tables.
#include "results.hpp"

#include <algorithm>

#include "members.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/codec/provenance.hpp"
#include "specs.hpp"

namespace otoc::codec {
namespace detail {
namespace {

json number() { return type("number"); }
json integer() { return type("integer"); }
json count() { return {{"type", "integer"}, {"minimum", 0}}; }
json string() { return type("string"); }
json numbers() { return array_of(number()); }
json strings() { return array_of(string()); }
// States stay inside the open unit box, but a state solved in logit
// coordinates, converted back, may round to 0 or 1 in double.
json unit_interval() { return {{"type", "number"}, {"minimum", 0}, {"maximum", 1}}; }
json unit_numbers() { return array_of(unit_interval()); }

const std::vector<Member<IterationRecord>> kIterateMembers = {
    {"k", count, "The iterate's index, 0..K.", [](const IterationRecord& r) { return json(r.k); }},
    {"J", number, "J(u_k).", [](const IterationRecord& r) { return json(r.J); }},
    {"theta", number, "Theta(u_k) (<= 0; 0 where the maximum principle holds).",
     [](const IterationRecord& r) { return json(r.theta); }},
    {"step", [] { return nullable(number()); },
     "beta^l, the step taken from u_k to u_{k+1}; null on the last iterate.",
     [](const IterationRecord& r) { return r.step ? json(*r.step) : json(nullptr); }},
    {"backtracks", [] { return nullable(integer()); },
     "l of that step (lbfgsb: line-search trials after the first); null on the last iterate.",
     [](const IterationRecord& r) { return r.step ? json(r.backtracks) : json(nullptr); }},
};

const std::vector<Member<SolveStats>> kStatsMembers = {
    {"forward_passes", count, "Integrations of the state and J.",
     [](const SolveStats& s) { return json(s.forward_passes); }},
    {"backward_passes", count, "RK4 costate sweeps (Theta and u* need them).",
     [](const SolveStats& s) { return json(s.backward_passes); }},
    {"gradient_passes", count,
     "Reverse sweeps through the RK4 stages (the exact gradient: each lbfgsb evaluation, and "
     "once at the end of hill_climb for gradient_norm).",
     [](const SolveStats& s) { return json(s.gradient_passes); }},
    {"solve_ms",
     [] {
       return json{{"type", "number"}, {"minimum", 0}};
     },
     "Wall time of the solve in milliseconds.",
     [](const SolveStats& s) { return json(s.solve_ms); }},
};

// What was integrated: a result's coordinates are never auto, which resolves
// to one of these.
std::vector<std::string> solved_coordinates() {
  return {name(Coordinates::plain), name(Coordinates::logit)};
}

const std::vector<Member<Restart>> kRestartMembers = {
    {"coordinates", [] { return names_enum(solved_coordinates()); },
     "The coordinates of the new attempt.",
     [](const Restart& r) { return json(name(r.coordinates)); }},
    {"reason", string, "Why the attempt so far was abandoned.",
     [](const Restart& r) { return json(r.reason); }},
};

const std::vector<Member<StartOutcome>> kStartMembers = {
    {"guess", [] { return ref("InitialGuess"); }, "The start's initial guess (solver.starts[i]).",
     [](const StartOutcome& s) { return guess_json(s.guess); }},
    {"J", [] { return nullable(number()); }, "J of its solution; null if it has none.",
     [](const StartOutcome& s) { return s.solved ? json(s.J) : json(nullptr); }},
    {"theta", [] { return nullable(number()); }, "Theta of its solution; null if it has none.",
     [](const StartOutcome& s) { return s.solved ? json(s.theta) : json(nullptr); }},
    {"gradient_norm", [] { return nullable(number()); },
     "gradient_norm of its solution; null if it has none.",
     [](const StartOutcome& s) { return s.solved ? json(s.gradient_norm) : json(nullptr); }},
    {"status", [] { return names_enum(names_of(kSolveStatuses)); }, "Why its solve stopped.",
     [](const StartOutcome& s) { return json(name(s.status)); }},
    {"iterations", count, "Iterations done (its last iterate's k).",
     [](const StartOutcome& s) { return json(s.iterations); }},
};

const std::vector<Member<ConstraintReport>> kConstraintMembers = {
    {"n_min",
     [] {
       return json{{"oneOf", {number(), {{"const", "max"}}}}};
     },
     "The floor asked for, or \"max\" for the highest floor any admissible control holds.",
     [](const ConstraintReport& c) { return c.n_min_max ? json("max") : json(c.n_min); }},
    {"x_min", number, "The floor on x asked for, if any.",
     [](const ConstraintReport& c) { return json(*c.x_min); },
     [](const ConstraintReport& c) { return c.x_min.has_value(); }},
    {"n_held", unit_interval,
     "The lowest n of the returned control on the state grid (t = j dt/2, j = 0..2N): the floor "
     "it holds.",
     [](const ConstraintReport& c) { return json(c.n_held); }},
    {"feasible", [] { return type("boolean"); },
     "Whether the returned control holds the floor to 1e-7 (always true for \"max\"); false: "
     "no admissible control was found to hold it, and the control returned is the max-min "
     "problem's.",
     [](const ConstraintReport& c) { return json(c.feasible); }},
    {"max_violation", number, "max_j (n_min - n_j)^+ over the state grid (and x's, with x_min).",
     [](const ConstraintReport& c) { return json(c.max_violation); }},
    {"multipliers", numbers,
     "The floor's multiplier density mu_j >= 0 at each state-grid point t = j dt/2 (positive "
     "where the floor binds); the Lagrangian is J + sum_j (dt/2) mu_j (n_j - n_min).",
     [](const ConstraintReport& c) { return json(c.multipliers); }},
    {"x_multipliers", numbers, "The same for x_min.",
     [](const ConstraintReport& c) { return json(c.x_multipliers); },
     [](const ConstraintReport& c) { return c.x_min.has_value(); }},
    {"active_arcs", [] { return array_of(array_of(number())); },
     "[[t_start, t_end], ...]: the maximal runs of state-grid points where a multiplier is "
     "positive.",
     [](const ConstraintReport& c) {
       json arcs = json::array();
       for (const auto& a : c.active_arcs) arcs.push_back({a[0], a[1]});
       return arcs;
     }},
    {"kkt_residual", number,
     "The largest of the Lagrangian's projected gradient per unit time (gradient_norm), "
     "max_j mu_j |n_j - n_min| and max_violation: 0 at a KKT point; converged at <= 1e-6.",
     [](const ConstraintReport& c) { return json(c.kkt_residual); }},
    {"price", [] { return nullable(number()); },
     "dJ*/dn_min = -sum_j (dt/2) mu_j, the marginal change of the optimum as the floor rises "
     "(<= 0); null for an infeasible floor or \"max\".",
     [](const ConstraintReport& c) { return c.price ? json(*c.price) : json(nullptr); }},
    {"outer_iterations", count, "Augmented-Lagrangian (or max-min) rounds, each an lbfgsb solve.",
     [](const ConstraintReport& c) { return json(c.outer_iterations); }},
    {"penalty", number,
     "The augmented Lagrangian's penalty weight at the returned round (absent for a max-min "
     "result): with the multipliers and the control, a neighbouring solve's warm start "
     "(solver.initial_guess.penalty).",
     [](const ConstraintReport& c) { return json(c.penalty); },
     [](const ConstraintReport& c) { return c.penalty > 0; }},
};

const std::vector<Member<Sensitivity>> kSensitivityMembers = {
    {"dJ", number,
     "dJ/dp of the discretised J at the returned control, exact to rounding (the discrete "
     "adjoint); for /control/u_max the sum of the active bounds' multipliers; with a floor, "
     "that of its Lagrangian.",
     [](const Sensitivity& s) { return json(s.dJ); }},
    {"elasticity", [] { return nullable(number()); },
     "(p / J) dJ/dp: the relative change of J per relative change of p; null where p or J is 0.",
     [](const Sensitivity& s) { return s.elasticity ? json(*s.elasticity) : json(nullptr); }},
};

// {pointer: {dJ, elasticity}} for every parameter a problem kind has.
json sensitivities_schema() {
  json s = {{"type", "object"}, {"additionalProperties", false}, {"properties", json::object()}};
  for (Parameter p : kParameters) s["properties"][parameter_pointer(p)] = ref("Sensitivity");
  return s;
}

const std::vector<Member<Trajectory>> kTrajectoryMembers = {
    {"t", numbers, "The grid t_i = i dt, i = 0..N.", [](const Trajectory& t) { return json(t.t); }},
    {"x", unit_numbers, "Fraction of cooperators at each t_i.",
     [](const Trajectory& t) { return json(t.x); }},
    {"n", unit_numbers, "The environment at each t_i.",
     [](const Trajectory& t) { return json(t.n); }},
    {"o", unit_numbers, "Public opinion at each t_i: the opinion model's only.",
     [](const Trajectory& t) { return json(t.o); },
     [](const Trajectory& t) { return !t.o.empty(); }},
};

const std::vector<Member<SolveResult>> kLambdaMembers = {
    {"x", numbers, "Costate of x at each t_i (logit coordinates: of logit x, lambda_x x(1-x)).",
     [](const SolveResult& r) { return json(r.lambda_x); }},
    {"n", numbers, "Costate of n at each t_i (logit coordinates: of logit n).",
     [](const SolveResult& r) { return json(r.lambda_n); }},
    {"o", numbers, "Costate of o at each t_i: the opinion problems' only.",
     [](const SolveResult& r) { return json(r.lambda_o); },
     [](const SolveResult& r) { return !r.lambda_o.empty(); }},
};

// The result's trajectory: the states', then the control and the costate.
const std::vector<Member<SolveResult>> kResultTrajectoryMembers = {
    {"u", numbers, "The returned control, one value per grid interval [t_i, t_{i+1}).",
     [](const SolveResult& r) { return json(r.u); }},
    {"lambda", [] { return members_schema(kLambdaMembers, "The costate along the trajectory."); },
     "The costate along the trajectory, in the coordinates solved in.",
     [](const SolveResult& r) { return write_members(kLambdaMembers, r); }},
    {"switching_function", numbers,
     "The incentive's switching function phi(t_i), whose sign is the bang-bang control's.",
     [](const SolveResult& r) { return json(r.switching_function); },
     [](const SolveResult& r) { return !r.switching_function.empty(); }},
};

json trajectory_schema(const char* description) {
  return members_schema(kTrajectoryMembers, description);
}

const std::vector<Member<SolveResult>> kResultMembers = {
    {"J", [] { return nullable(number()); },
     "J of the returned control; null only when the solve broke down before its first iterate.",
     [](const SolveResult& r) { return r.has_solution() ? json(r.J) : json(nullptr); }},
    {"theta", [] { return nullable(number()); },
     "Theta of the returned control (<= 0; 0 where the maximum principle holds); null without "
     "an iterate.",
     [](const SolveResult& r) { return r.has_solution() ? json(r.theta) : json(nullptr); }},
    {"gradient_norm", [] { return nullable(number()); },
     "Max-norm of the projected exact gradient of the discretised J per unit time, comparable "
     "with dH/du; 0 at a KKT point; null without an iterate.",
     [](const SolveResult& r) { return r.has_solution() ? json(r.gradient_norm) : json(nullptr); }},
    {"coordinates", [] { return names_enum(solved_coordinates()); }, "What was integrated.",
     [](const SolveResult& r) { return json(name(r.coordinates)); }},
    {"status", [] { return names_enum(names_of(kSolveStatuses)); },
     "Why the solve stopped: the iteration (or evaluation) budget ran out, a convergence test "
     "passed, no trial step improved J, it was cancelled, or it broke down numerically.",
     [](const SolveResult& r) { return json(name(r.status)); }},
    {"convergence", [] { return names_enum(names_of(kConvergences)); },
     "Whether the returned control is a solution, as the core judges it.",
     [](const SolveResult& r) { return json(name(r.convergence)); }},
    {"convergence_reason", string, "The verdict's reason, in one line.",
     [](const SolveResult& r) { return json(r.convergence_reason); }},
    {"iterations_done", count, "The last iterate's k (0 without an iterate).",
     [](const SolveResult& r) { return json(r.iterations_done()); }},
    {"history", [] { return array_of(ref("Iterate")); }, "Every iterate u_0 .. u_K.",
     [](const SolveResult& r) {
       json h = json::array();
       for (const IterationRecord& rec : r.history) h.push_back(to_json(rec));
       return h;
     }},
    {"trajectory",
     [] {
       json s = trajectory_schema(
           "The states under the returned control, with the control "
           "and the costate.");
       describe_members(kResultTrajectoryMembers, s);
       return s;
     },
     "States (N+1 points), control (N values) and costate on the grid, under the returned control.",
     [](const SolveResult& r) {
       json j = to_json_trajectory(r.trajectory);
       write_members(kResultTrajectoryMembers, r, j);
       return j;
     }},
    {"after", [] { return ref("Trajectory"); },
     "The uncontrolled continuation over after_horizon (empty arrays for none).",
     [](const SolveResult& r) { return to_json_trajectory(r.after); }},
    {"stats", [] { return ref("SolveStats"); }, "The passes and the time the solve took.",
     [](const SolveResult& r) { return to_json(r.stats); }},
    {"warnings", strings,
     "The game's, the solver's (J's rounding near the corners, a restart in logit coordinates) "
     "and a multi-start's remarks.",
     [](const SolveResult& r) { return json(r.warnings); }},
    {"starts", [] { return array_of(ref("StartOutcome")); },
     "Multi-start (solver.starts): every start's outcome, in order.",
     [](const SolveResult& r) {
       json starts = json::array();
       for (const StartOutcome& s : r.starts) starts.push_back(to_json(s));
       return starts;
     },
     [](const SolveResult& r) { return !r.starts.empty(); }},
    {"constraints", [] { return ref("ConstraintReport"); },
     "A floor's outcome (spec constraints), with the spec's constraints only.",
     [](const SolveResult& r) { return write_members(kConstraintMembers, *r.constraints); },
     [](const SolveResult& r) { return r.constraints.has_value(); }},
    {"switching_times", numbers,
     "The incentive's switching times (zeros of phi): with the switching function.",
     [](const SolveResult& r) { return json(r.switching_times); },
     [](const SolveResult& r) { return !r.switching_function.empty(); }},
    {"sensitivities", sensitivities_schema,
     "With solver.sensitivities: dJ/dp and the elasticity for every model parameter p of the "
     "problem, keyed by its JSON pointer in the spec (docs/sensitivities.md).",
     [](const SolveResult& r) {
       json j = json::object();
       for (const Sensitivity& s : r.sensitivities)
         j[parameter_pointer(s.parameter)] = write_members(kSensitivityMembers, s);
       return j;
     },
     [](const SolveResult& r) { return !r.sensitivities.empty(); }},
    {"sensitivities_of", [] { return names_enum(names_of(kSensitivityOfs)); },
     "What the sensitivities are of, from the convergence verdict: optimum (converged: by the "
     "envelope theorem dJ*/dp) or control (this control's J only).",
     [](const SolveResult& r) { return json(name(r.sensitivities_of)); },
     [](const SolveResult& r) { return !r.sensitivities.empty(); }},
    {"breakdown", string, "What broke down, in words (status breakdown only).",
     [](const SolveResult& r) { return json(r.breakdown); },
     [](const SolveResult& r) { return r.status == SolveStatus::breakdown; }},
};

const std::vector<Member<Provenance>> kProvenanceMembers = {
    {"otoc_version",
     [] {
       return json{{"type", "string"}, {"examples", {version()}}};
     },
     "The otoc version that wrote this (CHANGELOG.md says what each changed in the contract).",
     [](const Provenance& p) { return json(p.otoc_version); }},
    {"otoc_commit",
     [] {
       return json{{"type", "string"}, {"examples", {commit()}}};
     },
     "The git commit otoc was built from, or \"unknown\".",
     [](const Provenance& p) { return json(p.otoc_commit); }},
    {"spec_sha256",
     [] {
       return json{{"type", "string"}, {"pattern", "^[0-9a-f]{64}$"}};
     },
     "SHA-256 (hex) of the solved spec's canonical JSON text (RFC 8785: keys sorted, no "
     "whitespace, numbers as ECMAScript writes them), the spec with every default filled in.",
     [](const Provenance& p) { return json(p.spec_sha256); }},
};

const std::vector<Member<FixedPoint>> kFixedPointMembers = {
    {"x", number, "x of the fixed point.", [](const FixedPoint& p) { return json(p.x); }},
    {"n", number, "n of the fixed point.", [](const FixedPoint& p) { return json(p.n); }},
    {"kind", string, "Its stability in words: stable node, saddle, unstable focus, ...",
     [](const FixedPoint& p) { return json(p.kind); }},
    {"eigenvalues",
     [] {
       json c = {{"type", "object"},
                 {"properties", {{"re", number()}, {"im", number()}}},
                 {"required", {"re", "im"}},
                 {"additionalProperties", false}};
       return json{{"type", "array"}, {"items", c}, {"minItems", 2}, {"maxItems", 2}};
     },
     "The eigenvalues of the Jacobian there.",
     [](const FixedPoint& p) {
       json e = json::array();
       for (const Eigenvalue& v : p.eigenvalues) e.push_back({{"re", v.re}, {"im", v.im}});
       return e;
     }},
};

const std::vector<Member<Regime>> kRegimeMembers = {
    {"label", string,
     "The regime of the paper's Figure 1: TOC1, TOC2, TOC3, TOC4, V1, V2, OTOC, or boundary.",
     [](const Regime& r) { return json(r.label); }},
    {"outcome", string, "What the uncontrolled dynamics do, in words.",
     [](const Regime& r) { return json(r.outcome); }},
    {"a0", number, "a0 = R0 - T0.", [](const Regime& r) { return json(r.a0); }},
    {"b0", number, "b0 = S0 - P0.", [](const Regime& r) { return json(r.b0); }},
    {"G0", number, "g at the interior x* = 1/(1+theta), n = 0 (SPEC section 4).",
     [](const Regime& r) { return json(r.G0); }},
    {"G1", number, "g at x* and n = 1.", [](const Regime& r) { return json(r.G1); }},
    {"Delta", number, "The sign test of SPEC section 4 between V2 and OTOC.",
     [](const Regime& r) { return json(r.delta); }},
    {"fixed_points", [] { return array_of(ref("FixedPoint")); },
     "Fixed points of the uncontrolled dynamics: corners, edges and interior.",
     [](const Regime& r) {
       json points = json::array();
       for (const FixedPoint& p : r.fixed_points)
         points.push_back(write_members(kFixedPointMembers, p));
       return points;
     }},
    {"rho", number, "OTOC only: the heteroclinic cycle attracts iff rho > 1.",
     [](const Regime& r) { return json(*r.rho); },
     [](const Regime& r) { return r.rho.has_value(); }},
};

const std::vector<Member<SimulationResult>> kSimulationControlMembers = {
    {"u", numbers, "The fixed control, one value per grid interval (when one was given).",
     [](const SimulationResult& r) { return json(r.u); },
     [](const SimulationResult& r) { return !r.u.empty(); }},
};

const std::vector<Member<SimulationResult>> kSimulationMembers = {
    {"trajectory",
     [] {
       json s = trajectory_schema("The states on the grid, and the fixed control if any.");
       describe_members(kSimulationControlMembers, s);
       return s;
     },
     "The states on the grid t_i = i dt (and the control, if one was given).",
     [](const SimulationResult& r) {
       json j = to_json_trajectory(r.trajectory);
       write_members(kSimulationControlMembers, r, j);
       return j;
     }},
    {"regime", [] { return ref("Regime"); }, "The game's regime.",
     [](const SimulationResult& r) { return to_json(r.regime); }},
    {"warnings", strings, "Remarks about the game.",
     [](const SimulationResult& r) { return json(r.warnings); }},
};

auto optional_json = [](const auto& v) { return v ? json(*v) : json(nullptr); };

const std::vector<Member<SolveSummary>> kSummaryMembers = {
    {"J", number, "J of the solution.", [](const SolveSummary& s) { return json(s.J); }},
    {"theta", number, "Its Theta.", [](const SolveSummary& s) { return json(s.theta); }},
    {"gradient_norm", number, "Its gradient_norm (see the result's).",
     [](const SolveSummary& s) { return json(s.gradient_norm); }},
    {"solver_status", [] { return names_enum(names_of(kSolveStatuses)); },
     "Why the solve stopped (the result's status).",
     [](const SolveSummary& s) { return json(name(s.solver_status)); }},
    {"convergence", [] { return names_enum(names_of(kConvergences)); },
     "The core's verdict (the result's convergence).",
     [](const SolveSummary& s) { return json(name(s.convergence)); }},
    {"iterations_done", count, "The last iterate's k.",
     [](const SolveSummary& s) { return json(s.iterations_done); }},
    {"solve_ms",
     [] {
       return json{{"type", "number"}, {"minimum", 0}};
     },
     "Wall time of the solve in milliseconds.",
     [](const SolveSummary& s) { return json(s.solve_ms); }},
    {"x_T", unit_interval, "x at the horizon.", [](const SolveSummary& s) { return json(s.x_T); }},
    {"n_T", unit_interval, "n at the horizon.", [](const SolveSummary& s) { return json(s.n_T); }},
    {"o_T", [] { return nullable(unit_interval()); },
     "o at the horizon: the opinion problems'; null for the incentive.",
     [](const SolveSummary& s) { return optional_json(s.o_T); }},
    {"mean_abs_u",
     [] {
       return json{{"type", "number"}, {"minimum", 0}};
     },
     "Mean of |u| over the grid intervals.",
     [](const SolveSummary& s) { return json(s.mean_abs_u); }},
    {"max_abs_u",
     [] {
       return json{{"type", "number"}, {"minimum", 0}};
     },
     "Largest |u|.", [](const SolveSummary& s) { return json(s.max_abs_u); }},
    {"switches", [] { return nullable(count()); },
     "The incentive's sign changes of u along the grid (a bang-bang control's switches); null "
     "for the opinion problems.",
     [](const SolveSummary& s) { return optional_json(s.switches); }},
    {"n_lowest", unit_interval, "The lowest n of the returned trajectory (t_i = i dt).",
     [](const SolveSummary& s) { return json(s.n_lowest); }},
    {"n_mean", unit_interval,
     "The mean resource over [0, T_f]: the trapezoid rule's average of n on t_i = i dt.",
     [](const SolveSummary& s) { return json(s.n_mean); }},
    {"time_below_floor", [] { return nullable(number()); },
     "With a floor (constraints.n_min a number): the time n spends more than 1e-6 below it on "
     "the trajectory (dt per point t_i); null without one.",
     [](const SolveSummary& s) { return optional_json(s.time_below_floor); }},
    {"max_violation", [] { return nullable(number()); },
     "With a floor: the result's constraints.max_violation; null without one.",
     [](const SolveSummary& s) { return optional_json(s.max_violation); }},
    {"price", [] { return nullable(number()); },
     "With a floor it holds: dJ*/dn_min, the result's constraints.price; null otherwise.",
     [](const SolveSummary& s) { return optional_json(s.price); }},
    {"regime", string, "The game's regime label (see Regime).",
     [](const SolveSummary& s) { return json(s.regime); }},
    {"warnings", strings, "The result's warnings.",
     [](const SolveSummary& s) { return json(s.warnings); }},
};

// A regime request's answer: the regime, and these.
const std::vector<Member<Game>> kRegimeRequestMembers = {
    {"warnings", strings, "Remarks about the game (A1 not making defection dominant).",
     [](const Game& g) { return json(warnings(g)); }},
};

const std::vector<Member<FieldError>> kFieldErrorMembers = {
    {"pointer", string,
     "The JSON pointer (RFC 6901) of the member of the document sent; \"\" for the document "
     "itself.",
     [](const FieldError& e) { return json(e.pointer); }},
    {"message", string, "What is wrong with it.",
     [](const FieldError& e) { return json(e.message); }},
};

}  // namespace

json to_json_trajectory(const Trajectory& t) { return write_members(kTrajectoryMembers, t); }

}  // namespace detail

const char* parameter_pointer(Parameter p) {
  switch (p) {
    case Parameter::theta: return "/game/theta";
    case Parameter::epsilon: return "/game/epsilon";
    case Parameter::gamma: return "/game/gamma";
    case Parameter::A0_R: return "/game/A0/0";
    case Parameter::A0_S: return "/game/A0/1";
    case Parameter::A0_T: return "/game/A0/2";
    case Parameter::A0_P: return "/game/A0/3";
    case Parameter::A1_R: return "/game/A1/0";
    case Parameter::A1_S: return "/game/A1/1";
    case Parameter::A1_T: return "/game/A1/2";
    case Parameter::A1_P: return "/game/A1/3";
    case Parameter::C1: return "/objective/C1";
    case Parameter::C2: return "/objective/C2";
    case Parameter::x0: return "/initial/x";
    case Parameter::n0: return "/initial/n";
    case Parameter::o0: return "/initial/o";
    case Parameter::u_max: return "/control/u_max";
  }
  return "";
}

namespace detail {

const std::vector<std::string>& summary_columns() {
  static const std::vector<std::string> columns = [] {
    std::vector<std::string> out;
    for (const auto& m : kSummaryMembers) out.push_back(m.key);
    return out;
  }();
  return columns;
}

const std::vector<std::string>& provenance_columns() {
  static const std::vector<std::string> columns = [] {
    std::vector<std::string> out;
    for (const auto& m : kProvenanceMembers) out.push_back(m.key);
    return out;
  }();
  return columns;
}

json summary_schema(bool with_provenance) {
  json s = members_schema(kSummaryMembers,
                          "One solve in a few numbers: a job's summary and a sweep row's.");
  // Summaries an earlier release stored (and serves as stored) have no floor.
  auto& required = s["required"];
  for (const char* key : {"n_lowest", "n_mean", "time_below_floor", "max_violation", "price"})
    required.erase(std::remove(required.begin(), required.end(), key), required.end());
  if (with_provenance) describe_members(kProvenanceMembers, s);
  return s;
}

json provenance_schema() {
  return members_schema(kProvenanceMembers, "Who wrote a document, and from which spec.");
}

void add_result_schemas(json& defs) {
  defs["Iterate"] = members_schema(
      kIterateMembers,
      "One iterate u_k: in a result's history, a job's progress and its iteration events.");
  defs["SolveStats"] = members_schema(kStatsMembers, "The passes and the time a solve took.");
  defs["Restart"] = members_schema(
      kRestartMembers,
      "The iterates so far are abandoned and the solve starts again at k = 0 (coordinates auto "
      "falling back to logit).");
  defs["InitialGuess"] = any_guess_schema();
  defs["InitialGuess"]["description"] = "An initial guess, as solver.initial_guess takes it.";
  defs["StartOutcome"] = members_schema(kStartMembers, "One start of a multi-start solve.");
  defs["Trajectory"] = trajectory_schema("States on the grid t_i = i dt.");
  defs["Sensitivity"] =
      members_schema(kSensitivityMembers, "The sensitivity of J to one model parameter.");
  defs["ConstraintReport"] = members_schema(
      kConstraintMembers, "A floor's outcome: what it holds, where it binds, its price.");
  json result = members_schema(kResultMembers, "What a solve returns.");
  describe_members(kProvenanceMembers, result);
  defs["SolveResult"] = std::move(result);
  defs["FixedPoint"] = members_schema(kFixedPointMembers, "A fixed point of the dynamics (u = 0).");
  defs["Regime"] = members_schema(kRegimeMembers, "The regime of a game (SPEC section 4).");
  json regime_result = defs["Regime"];
  regime_result["description"] = "A regime request's answer: the regime and the game's warnings.";
  describe_members(kRegimeRequestMembers, regime_result);
  defs["RegimeResult"] = std::move(regime_result);
  json simulation = members_schema(kSimulationMembers, "What a simulation returns.");
  describe_members(kProvenanceMembers, simulation);
  defs["SimulationResult"] = std::move(simulation);
  defs["SolveSummary"] = summary_schema(true);
  defs["FieldError"] = members_schema(kFieldErrorMembers, "One bad member of a request.");
  defs["FieldErrors"] = array_of(ref("FieldError"));
  defs["FieldErrors"]["description"] = "Every bad member of a request, not only the first.";
}

}  // namespace detail

json to_json(const IterationRecord& r) { return detail::write_members(detail::kIterateMembers, r); }
json to_json(const SolveStats& s) { return detail::write_members(detail::kStatsMembers, s); }
json to_json(const ConstraintReport& c) {
  return detail::write_members(detail::kConstraintMembers, c);
}
json to_json(const Restart& r) { return detail::write_members(detail::kRestartMembers, r); }
json to_json(const Trajectory& t) { return detail::to_json_trajectory(t); }
json to_json(const StartOutcome& s) { return detail::write_members(detail::kStartMembers, s); }
json to_json(const SolveResult& r) { return detail::write_members(detail::kResultMembers, r); }
json to_json(const SolveResult& r, const Provenance& p) {
  json j = to_json(r);
  detail::write_members(detail::kProvenanceMembers, p, j);
  return j;
}
json to_json(const Regime& r) { return detail::write_members(detail::kRegimeMembers, r); }
json to_json(const SimulationResult& r) {
  return detail::write_members(detail::kSimulationMembers, r);
}
json to_json(const SimulationResult& r, const Provenance& p) {
  json j = to_json(r);
  detail::write_members(detail::kProvenanceMembers, p, j);
  return j;
}
json to_json(const SolveSummary& s) { return detail::write_members(detail::kSummaryMembers, s); }
json to_json(const SolveSummary& s, const Provenance& p) {
  json j = to_json(s);
  detail::write_members(detail::kProvenanceMembers, p, j);
  return j;
}
json to_json(const Provenance& p) { return detail::write_members(detail::kProvenanceMembers, p); }
json to_json(const std::vector<FieldError>& errors) {
  json j = json::array();
  for (const FieldError& e : errors)
    j.push_back(detail::write_members(detail::kFieldErrorMembers, e));
  return j;
}

json regime_result(const Game& game) {
  json j = to_json(classify(game));
  detail::write_members(detail::kRegimeRequestMembers, game, j);
  return j;
}

}  // namespace otoc::codec
