#include "otoc/codec/codec.hpp"

#include <algorithm>
#include <cmath>

#include "reader.hpp"

namespace otoc::codec {
namespace {

using detail::Reader;

const std::vector<std::string> kProblems = {"incentive", "propaganda", "awareness"};
const std::vector<std::string> kModels = {"game", "opinion"};
const std::vector<std::string> kTargets = {"R0", "S0", "T0", "P0", "R1", "S1", "T1", "P1"};
const std::vector<std::string> kGuesses = {"zero", "constant", "sign_feedback", "values"};
const std::vector<std::string> kCoordinates = {"auto", "plain", "logit"};
const std::vector<std::string> kMethods = {"hill_climb", "lbfgsb"};

// One initial guess, as solver.initial_guess and each of solver.starts.
void read_guess(Reader guess, InitialGuess& g) {
  const int kind = guess.choice("type", kGuesses, true);
  if (kind >= 0) g.kind = static_cast<GuessKind>(kind);
  const GuessKind k = g.kind;
  if (k == GuessKind::constant)
    guess.number("value", g.value, true);
  else
    guess.forbid("value", "only the \"constant\" initial guess takes a value");
  if (k == GuessKind::values)
    guess.numbers("values", g.values, true);
  else
    guess.forbid("values", "only the \"values\" initial guess takes values");
  if (k == GuessKind::sign_feedback) {
    if (guess.has("threshold")) {
      double x_c = 0;
      guess.number("threshold", x_c);
      g.threshold = x_c;
    }
  } else {
    guess.forbid("threshold", "only the \"sign_feedback\" initial guess takes a threshold");
  }
  guess.finish();
}

json guess_json(const InitialGuess& g) {
  json j = {{"type", name(g.kind)}};
  if (g.kind == GuessKind::constant) j["value"] = g.value;
  if (g.kind == GuessKind::values) j["values"] = g.values;
  if (g.threshold) j["threshold"] = *g.threshold;
  return j;
}

void read_game(Reader game, Game& g) {
  game.payoffs("A0", g.A0, true);
  game.payoffs("A1", g.A1);
  game.number("theta", g.theta);
  game.number("gamma", g.gamma);
  game.number("epsilon", g.epsilon);
  game.finish();
}

void read_initial(Reader in, InitialState& s, bool opinion, const char* owner) {
  in.number("x", s.x, true);
  in.number("n", s.n, true);
  if (opinion)
    in.number("o", s.o, true);
  else
    in.forbid("o", std::string("the ") + owner + " has no opinion state o");
  in.finish();
}

// Range errors from the core are reported unless the same field already has
// a type error (whose default value would otherwise be blamed twice).
[[noreturn]] void fail(std::vector<FieldError> errors) { throw InvalidSpec(std::move(errors)); }

void merge_and_throw(std::vector<FieldError> parse_errors, std::vector<FieldError> range_errors) {
  for (auto& e : range_errors) {
    const bool shadowed = std::any_of(parse_errors.begin(), parse_errors.end(), [&](const auto& p) {
      return e.pointer.rfind(p.pointer, 0) == 0 || p.pointer.rfind(e.pointer, 0) == 0;
    });
    if (!shadowed) parse_errors.push_back(std::move(e));
  }
  if (!parse_errors.empty()) fail(std::move(parse_errors));
}

json payoffs_json(const Payoffs& p) { return json::array({p.R, p.S, p.T, p.P}); }

json game_json(const Game& g, bool opinion) {
  json j = {{"A0", payoffs_json(g.A0)},
            {"A1", payoffs_json(g.A1)},
            {"theta", g.theta},
            {"epsilon", g.epsilon}};
  if (opinion) j["gamma"] = g.gamma;
  return j;
}

json initial_json(const InitialState& s, bool opinion) {
  json j = {{"x", s.x}, {"n", s.n}};
  if (opinion) j["o"] = s.o;
  return j;
}

json trajectory_json(const Trajectory& t) {
  json j = {{"t", t.t}, {"x", t.x}, {"n", t.n}};
  if (!t.o.empty()) j["o"] = t.o;
  return j;
}

}  // namespace

ProblemSpec parse_problem(const json& doc) {
  std::vector<FieldError> errors;
  Reader root(&doc, "", errors);
  if (!root.present()) fail(std::move(errors));

  const int problem = root.choice("problem", kProblems, true);
  if (problem < 0) fail(std::move(errors));  // every default below depends on it
  ProblemSpec s = default_spec(static_cast<ProblemKind>(problem));
  const bool opinion = model_of(s.problem) == ModelKind::opinion;

  read_game(root.object("game", true), s.game);
  read_initial(root.object("initial", true), s.initial, opinion,
               opinion ? "opinion model" : "incentive problem (game model)");
  root.number("horizon", s.horizon);

  Reader objective = root.object("objective");
  objective.number("C1", s.C1);
  objective.number("C2", s.C2);
  objective.finish();

  Reader control = root.object("control");
  if (opinion) {
    const std::string why =
        s.problem == ProblemKind::propaganda
            ? "applies to the incentive problem only; propaganda controls are unbounded"
            : "applies to the incentive problem only; awareness controls are any u >= 0";
    control.forbid("u_max", why);
    control.forbid("target", why);
  } else {
    control.number("u_max", s.u_max);
    if (int t = control.choice("target", kTargets); t >= 0) s.target = static_cast<PayoffEntry>(t);
  }
  control.finish();

  Reader solver = root.object("solver");
  SolverOptions& o = s.solver;
  solver.integer("iterations", o.iterations);
  solver.number("dt", o.dt);
  solver.number("alpha", o.alpha);
  solver.number("beta", o.beta);
  solver.number("theta_tolerance", o.theta_tolerance);
  solver.integer("max_backtracks", o.max_backtracks);
  if (int c = solver.choice("coordinates", kCoordinates); c >= 0)
    o.coordinates = static_cast<Coordinates>(c);
  Reader guess = solver.object("initial_guess");
  if (guess.present()) read_guess(guess, o.initial_guess);
  if (int m = solver.choice("method", kMethods); m >= 0) o.method = static_cast<SolverMethod>(m);
  Reader lbfgsb = solver.object("lbfgsb");
  lbfgsb.integer("memory", o.lbfgsb.memory);
  lbfgsb.number("gradient_tolerance", o.lbfgsb.gradient_tolerance);
  lbfgsb.number("f_tolerance", o.lbfgsb.f_tolerance);
  lbfgsb.integer("max_evaluations", o.lbfgsb.max_evaluations);
  lbfgsb.finish();
  if (const json* starts = solver.field("starts")) {
    const std::string ptr = solver.child("starts");
    if (!starts->is_array() || starts->empty()) {
      solver.error(ptr, "must be a non-empty array of initial guesses");
    } else if (guess.present()) {
      solver.error(ptr, "give either initial_guess or starts, not both");
    } else if (starts->size() > kMaxStarts) {
      solver.error(ptr, "may hold at most " + std::to_string(kMaxStarts) + " initial guesses");
    } else {
      o.starts.resize(starts->size());
      for (std::size_t i = 0; i < starts->size(); ++i) {
        const json& item = (*starts)[i];
        const std::string item_ptr = ptr + "/" + std::to_string(i);
        if (!item.is_object()) {
          solver.error(item_ptr, "must be a JSON object (an initial guess)");
          continue;
        }
        read_guess(Reader(&item, item_ptr, errors), o.starts[i]);
      }
    }
  }
  solver.integer("threads", o.threads);
  solver.finish();

  root.number("after_horizon", s.after_horizon);
  root.finish();
  merge_and_throw(std::move(errors), validate(s));
  return s;
}

SimulationSpec parse_simulation(const json& doc) {
  std::vector<FieldError> errors;
  SimulationSpec s;
  Reader root(&doc, "", errors);
  if (!root.present()) fail(std::move(errors));
  const int model = root.choice("model", kModels, true);
  if (model < 0) fail(std::move(errors));
  s.model = static_cast<ModelKind>(model);
  const bool opinion = s.model == ModelKind::opinion;

  read_game(root.object("game", true), s.game);
  read_initial(root.object("initial", true), s.initial, opinion,
               opinion ? "opinion model" : "game model");
  root.number("horizon", s.horizon);
  root.number("dt", s.dt);

  Reader control = root.object("control");
  if (control.present()) {
    FixedControl fc;
    if (int p = control.choice("problem", kProblems, true); p >= 0)
      fc.problem = static_cast<ProblemKind>(p);
    if (fc.problem == ProblemKind::incentive) {
      if (int t = control.choice("target", kTargets); t >= 0)
        fc.target = static_cast<PayoffEntry>(t);
    } else {
      control.forbid("target", "applies to incentive controls only");
    }
    control.numbers("values", fc.values, true);
    s.control = std::move(fc);
  }
  control.finish();
  root.finish();
  merge_and_throw(std::move(errors), validate(s));
  return s;
}

Game parse_regime(const json& doc) {
  if (doc.is_object() && doc.contains("problem")) return parse_problem(doc).game;
  if (doc.is_object() && doc.contains("model")) return parse_simulation(doc).game;
  std::vector<FieldError> errors;
  Game g;
  Reader root(&doc, "", errors);
  if (!root.present()) fail(std::move(errors));
  read_game(root.object("game", true), g);
  root.finish();
  merge_and_throw(std::move(errors), validate(g));
  return g;
}

json to_json(const ProblemSpec& s) {
  const bool opinion = model_of(s.problem) == ModelKind::opinion;
  const SolverOptions& o = s.solver;
  json solver = {{"method", name(o.method)},
                 {"iterations", o.iterations},
                 {"dt", o.dt},
                 {"alpha", o.alpha},
                 {"beta", o.beta},
                 {"theta_tolerance", o.theta_tolerance},
                 {"max_backtracks", o.max_backtracks},
                 {"coordinates", name(o.coordinates)}};
  // The settings of lbfgsb and of multi-start appear with them (the parser
  // takes them always, so a spec round-trips either way).
  if (o.method == SolverMethod::lbfgsb)
    solver["lbfgsb"] = {{"memory", o.lbfgsb.memory},
                        {"gradient_tolerance", o.lbfgsb.gradient_tolerance},
                        {"f_tolerance", o.lbfgsb.f_tolerance},
                        {"max_evaluations", o.lbfgsb.max_evaluations}};
  // Multi-start replaces initial_guess (the parser takes one or the other).
  if (o.starts.empty()) {
    solver["initial_guess"] = guess_json(o.initial_guess);
  } else {
    solver["threads"] = o.threads;
    solver["starts"] = json::array();
    for (const InitialGuess& g : o.starts) solver["starts"].push_back(guess_json(g));
  }
  json j = {{"problem", name(s.problem)},
            {"game", game_json(s.game, opinion)},
            {"initial", initial_json(s.initial, opinion)},
            {"horizon", s.horizon},
            {"objective", {{"C1", s.C1}, {"C2", s.C2}}},
            {"solver", solver},
            {"after_horizon", s.after_horizon}};
  if (!opinion) j["control"] = {{"u_max", s.u_max}, {"target", name(s.target)}};
  return j;
}

json to_json(const SimulationSpec& s) {
  const bool opinion = s.model == ModelKind::opinion;
  json j = {{"model", name(s.model)},
            {"game", game_json(s.game, opinion)},
            {"initial", initial_json(s.initial, opinion)},
            {"horizon", s.horizon},
            {"dt", s.dt}};
  if (s.control) {
    j["control"] = {{"problem", name(s.control->problem)}, {"values", s.control->values}};
    if (s.control->problem == ProblemKind::incentive)
      j["control"]["target"] = name(s.control->target);
  }
  return j;
}

json to_json(const IterationRecord& r) {
  return {{"k", r.k},
          {"J", r.J},
          {"theta", r.theta},
          {"step", r.step ? json(*r.step) : json(nullptr)},
          {"backtracks", r.step ? json(r.backtracks) : json(nullptr)}};
}

IterationRecord parse_iteration(const json& j) {
  IterationRecord r{j.at("k").get<int>(), j.at("J").get<double>(), j.at("theta").get<double>(),
                    std::nullopt, 0};
  if (!j.at("step").is_null()) {
    r.step = j.at("step").get<double>();
    r.backtracks = j.at("backtracks").get<int>();
  }
  return r;
}

json to_json(const SolveStats& s) {
  return {{"forward_passes", s.forward_passes},
          {"backward_passes", s.backward_passes},
          {"gradient_passes", s.gradient_passes},
          {"solve_ms", s.solve_ms}};
}

SolveStats parse_stats(const json& j) {
  SolveStats s;
  s.forward_passes = j.at("forward_passes").get<long>();
  s.backward_passes = j.at("backward_passes").get<long>();
  // Results stored before lbfgsb existed have no gradient passes.
  s.gradient_passes = j.value("gradient_passes", 0L);
  s.solve_ms = j.at("solve_ms").get<double>();
  return s;
}

json to_json(const StartOutcome& s) {
  return {{"guess", guess_json(s.guess)},
          {"J", s.solved ? json(s.J) : json(nullptr)},
          {"theta", s.solved ? json(s.theta) : json(nullptr)},
          {"gradient_norm", s.solved ? json(s.gradient_norm) : json(nullptr)},
          {"status", name(s.status)},
          {"iterations", s.iterations}};
}

json to_json(const Restart& r) {
  return {{"coordinates", name(r.coordinates)}, {"reason", r.reason}};
}

json to_json(const SolveResult& r) {
  json history = json::array();
  for (const auto& rec : r.history) history.push_back(to_json(rec));
  json trajectory = trajectory_json(r.trajectory);
  trajectory["u"] = r.u;
  trajectory["lambda"] = {{"x", r.lambda_x}, {"n", r.lambda_n}};
  if (!r.lambda_o.empty()) trajectory["lambda"]["o"] = r.lambda_o;
  if (!r.switching_function.empty()) trajectory["switching_function"] = r.switching_function;
  const bool solved = r.has_solution();
  json j = {{"J", solved ? json(r.J) : json(nullptr)},
            {"theta", solved ? json(r.theta) : json(nullptr)},
            {"gradient_norm", solved ? json(r.gradient_norm) : json(nullptr)},
            {"coordinates", name(r.coordinates)},
            {"status", name(r.status)},
            {"convergence", name(r.convergence)},
            {"convergence_reason", r.convergence_reason},
            {"iterations_done", r.iterations_done()},
            {"history", history},
            {"trajectory", trajectory},
            {"after", trajectory_json(r.after)},
            {"stats", to_json(r.stats)},
            {"warnings", r.warnings}};
  if (!r.starts.empty()) {
    j["starts"] = json::array();
    for (const StartOutcome& s : r.starts) j["starts"].push_back(to_json(s));
  }
  if (!r.switching_function.empty()) j["switching_times"] = r.switching_times;
  if (r.status == SolveStatus::breakdown) j["breakdown"] = r.breakdown;
  return j;
}

json to_json(const Regime& r) {
  json points = json::array();
  for (const auto& p : r.fixed_points) {
    points.push_back({{"x", p.x},
                      {"n", p.n},
                      {"kind", p.kind},
                      {"eigenvalues",
                       {{{"re", p.eigenvalues[0].re}, {"im", p.eigenvalues[0].im}},
                        {{"re", p.eigenvalues[1].re}, {"im", p.eigenvalues[1].im}}}}});
  }
  json j = {
      {"label", r.label}, {"outcome", r.outcome}, {"a0", r.a0},       {"b0", r.b0},
      {"G0", r.G0},       {"G1", r.G1},           {"Delta", r.delta}, {"fixed_points", points}};
  if (r.rho) j["rho"] = *r.rho;
  return j;
}

json to_json(const SimulationResult& r) {
  json trajectory = trajectory_json(r.trajectory);
  if (!r.u.empty()) trajectory["u"] = r.u;
  return {{"trajectory", trajectory}, {"regime", to_json(r.regime)}, {"warnings", r.warnings}};
}

json to_json(const std::vector<FieldError>& errors) {
  json j = json::array();
  for (const auto& e : errors) j.push_back({{"pointer", e.pointer}, {"message", e.message}});
  return j;
}

json defaults() {
  json problems = json::object();
  for (ProblemKind p : {ProblemKind::incentive, ProblemKind::propaganda, ProblemKind::awareness})
    problems[name(p)] = to_json(default_spec(p));
  json simulations = json::object();
  for (ModelKind m : {ModelKind::game, ModelKind::opinion}) {
    SimulationSpec s;
    s.model = m;
    simulations[name(m)] = to_json(s);
  }
  return {{"problems", std::move(problems)},
          {"simulations", std::move(simulations)},
          {"required", {"/problem", "/game/A0", "/initial"}}};
}

}  // namespace otoc::codec
