#include "otoc/codec/codec.hpp"

#include <algorithm>
#include <cmath>

#include "specs.hpp"

namespace otoc::codec {
namespace detail {

json guess_json(const InitialGuess& g) {
  json j = {{"type", name(g.kind)}};
  if (g.kind == GuessKind::constant) j["value"] = g.value;
  if (g.kind == GuessKind::values) j["values"] = g.values;
  if (g.threshold) j["threshold"] = *g.threshold;
  if (!g.multipliers.empty()) j["multipliers"] = g.multipliers;
  if (g.penalty) j["penalty"] = *g.penalty;
  return j;
}

}  // namespace detail

namespace {

using detail::guess_json;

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

// The objective's members beyond C1 and C2 appear when they differ from the
// paper's (n^2, no discount, no terminal reward), so that a spec without them
// keeps its canonical text and spec_sha256.
json objective_json(const ProblemSpec& s) {
  json j = {{"C1", s.C1}, {"C2", s.C2}};
  if (s.reward.kind == RewardKind::log)
    j["reward"] = {{"type", "log"}};
  else if (s.reward.p != 2)
    j["reward"] = {{"type", "power"}, {"p", s.reward.p}};
  if (s.discount != 0) j["discount"] = s.discount;
  if (s.terminal != 0) j["terminal"] = s.terminal;
  return j;
}

}  // namespace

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
  // Written only when asked for, so a spec without it keeps its spec_sha256.
  if (o.sensitivities) solver["sensitivities"] = true;
  json j = {{"problem", name(s.problem)},
            {"game", game_json(s.game, opinion)},
            {"initial", initial_json(s.initial, opinion)},
            {"horizon", s.horizon},
            {"objective", objective_json(s)},
            {"solver", solver},
            {"after_horizon", s.after_horizon}};
  if (!opinion) j["control"] = {{"u_max", s.u_max}, {"target", name(s.target)}};
  if (const auto& f = s.constraints) {
    json c = {{"n_min", f->n_min_max ? json("max") : json(f->n_min)}};
    if (f->x_min) c["x_min"] = *f->x_min;
    j["constraints"] = c;
  }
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

IterationRecord parse_iteration(const json& j) {
  IterationRecord r{j.at("k").get<int>(), j.at("J").get<double>(), j.at("theta").get<double>(),
                    std::nullopt, 0};
  if (!j.at("step").is_null()) {
    r.step = j.at("step").get<double>();
    r.backtracks = j.at("backtracks").get<int>();
  }
  return r;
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

ConstraintReport parse_constraints(const json& j) {
  ConstraintReport c;
  const json& n_min = j.at("n_min");
  c.n_min_max = n_min.is_string();
  if (c.n_min_max && n_min != "max") throw std::invalid_argument("constraints.n_min");
  if (!c.n_min_max) c.n_min = n_min.get<double>();
  if (j.contains("x_min")) c.x_min = j.at("x_min").get<double>();
  c.n_held = j.at("n_held").get<double>();
  c.feasible = j.at("feasible").get<bool>();
  c.max_violation = j.at("max_violation").get<double>();
  c.multipliers = j.at("multipliers").get<std::vector<double>>();
  if (j.contains("x_multipliers"))
    c.x_multipliers = j.at("x_multipliers").get<std::vector<double>>();
  for (const json& arc : j.at("active_arcs"))
    c.active_arcs.push_back({arc.at(0).get<double>(), arc.at(1).get<double>()});
  c.kkt_residual = j.at("kkt_residual").get<double>();
  if (!j.at("price").is_null()) c.price = j.at("price").get<double>();
  c.outer_iterations = j.at("outer_iterations").get<int>();
  if (j.contains("penalty")) c.penalty = j.at("penalty").get<double>();  // stored before it
  return c;
}

json defaults() {
  json problems = json::object();
  std::vector<std::string> required;  // every problem's, in the tables' order
  for (ProblemKind p : kProblemKinds) {
    problems[name(p)] = to_json(default_spec(p));
    for (const std::string& pointer : detail::required_pointers(p))
      if (std::find(required.begin(), required.end(), pointer) == required.end())
        required.push_back(pointer);
  }
  json simulations = json::object();
  for (ModelKind m : kModelKinds) {
    SimulationSpec s;
    s.model = m;
    simulations[name(m)] = to_json(s);
  }
  // What solver holds beside a problem's defaults, with its defaults: the
  // settings of lbfgsb (written with that method) and the starts' threads
  // (written with starts), as a spec solved so has them.
  ProblemSpec with = default_spec(ProblemKind::propaganda);
  with.solver.method = SolverMethod::lbfgsb;
  with.solver.starts = {with.solver.initial_guess};
  const json solver = to_json(with)["solver"];
  return {{"problems", std::move(problems)},
          {"simulations", std::move(simulations)},
          {"solver", {{"lbfgsb", solver["lbfgsb"]}, {"threads", solver["threads"]}}},
          {"required", std::move(required)}};
}

}  // namespace otoc::codec
