// The codec as a program, for the schema tests (test_schemas.py), which hold
// its JSON Schemas to what it reads and writes:
//   codec_tool schema      the schema bundle
//   codec_tool parse       stdin {"cases": [{"kind", "doc"}, ...]}: for each,
//                          "accepted" or the codec's errors [{pointer, message}]
//   codec_tool canonical   stdin [problem spec, ...]: each solved spec, its
//                          canonical text and its provenance
//   codec_tool jcs         stdin [JSON value, ...]: each one's canonical text
//   codec_tool samples     {schema name: [documents the codec writes]}, from
//                          solves, simulations and sweeps that reach every member
#include <iostream>
#include <iterator>
#include <string>

#include "otoc/codec/codec.hpp"
#include "otoc/codec/json_text.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/codec/schema.hpp"
#include "otoc/codec/sweep.hpp"
#include "otoc/solver.hpp"
#include "otoc/summary.hpp"

using namespace otoc;
using nlohmann::json;
using nlohmann::ordered_json;

namespace {

json read_stdin() {
  const std::string text(std::istreambuf_iterator<char>(std::cin), {});
  return codec::parse_json_text(text, 1000);
}

json parse_cases(const json& input) {
  json out = json::array();
  for (const json& c : input.at("cases")) {
    const std::string kind = c.at("kind");
    const json& doc = c.at("doc");
    try {
      if (kind == "problem")
        codec::parse_problem(doc);
      else if (kind == "simulation")
        codec::parse_simulation(doc);
      else if (kind == "regime")
        codec::parse_regime(doc);
      else if (kind == "sweep")
        codec::parse_sweep(doc);
      else
        throw std::invalid_argument("unknown kind " + kind);
      out.push_back("accepted");
    } catch (const InvalidSpec& e) {
      out.push_back(codec::to_json(e.errors()));
    }
  }
  return out;
}

json canonical(const json& specs) {
  json out = json::array();
  for (const json& doc : specs) {
    const ProblemSpec spec = codec::parse_problem(doc);
    const json solved = codec::to_json(spec);
    out.push_back({{"spec", solved},
                   {"text", codec::canonical_text(solved)},
                   {"provenance", codec::to_json(codec::provenance(spec))}});
  }
  return out;
}

ProblemSpec spec_of(const json& doc) { return codec::parse_problem(doc); }

struct Samples {
  json all = json::object();
  void add(const std::string& schema, json doc) { all[schema].push_back(std::move(doc)); }

  void solved(const ProblemSpec& spec, SolveHooks hooks = {}) {
    hooks.on_restart = [this](const Restart& r) { add("Restart", codec::to_json(r)); };
    const SolveResult r = solve(spec, hooks);
    const codec::Provenance p = codec::provenance(spec);
    add("SolveResult", codec::to_json(r, p));
    for (const IterationRecord& rec : r.history) add("Iterate", codec::to_json(rec));
    add("SolveStats", codec::to_json(r.stats));
    for (const StartOutcome& s : r.starts) add("StartOutcome", codec::to_json(s));
    if (r.has_solution()) add("SolveSummary", codec::to_json(summarise(spec, r), p));
    add("ProblemSpec", codec::to_json(spec));
  }
};

json samples() {
  Samples s;
  const json base = {{"game", {{"A0", {4.5, 4, 3, 3}}}}, {"horizon", 5}, {"after_horizon", 2}};
  auto problem = [&](const char* kind, json solver) {
    json doc = base;
    doc["problem"] = kind;
    doc["initial"] = {{"x", 0.5}, {"n", 0.3}};
    if (std::string(kind) != "incentive") doc["initial"]["o"] = 0.3;
    doc["solver"] = std::move(solver);
    return spec_of(doc);
  };
  // Each problem under each method; a multi-start; a sign-feedback start.
  for (const char* kind : {"incentive", "propaganda", "awareness"}) {
    s.solved(problem(kind, {{"iterations", 3}}));
    s.solved(problem(kind, {{"iterations", 3}, {"method", "lbfgsb"}}));
    s.solved(
        problem(kind, {{"iterations", 2},
                       {"starts", {{{"type", "zero"}}, {{"type", "constant"}, {"value", 0.5}}}},
                       {"threads", 2}}));
  }
  s.solved(problem("incentive", {{"iterations", 2},
                                 {"initial_guess", {{"type", "sign_feedback"}, {"threshold", 0.6}}},
                                 {"coordinates", "logit"}}));
  s.solved(problem("incentive",
                   {{"iterations", 1},
                    {"starts",
                     {{{"type", "sign_feedback"}, {"threshold", 0.6}},
                      {{"type", "values"}, {"values", std::vector<double>(500, -0.25)}}}}}));
  s.solved(problem(
      "incentive",
      {{"iterations", 2},
       {"initial_guess", {{"type", "values"}, {"values", std::vector<double>(500, 0.25)}}}}));
  // Floors: held (with one on x, so x_min and its multipliers appear), the
  // highest holdable, and one n(0) = 0.3 cannot hold (price null).
  auto floored = [&](const char* kind, json constraints) {
    ProblemSpec spec = problem(kind, {{"iterations", 20}, {"method", "lbfgsb"}, {"dt", 0.05}});
    json doc = codec::to_json(spec);
    doc["constraints"] = std::move(constraints);
    return spec_of(doc);
  };
  s.solved(floored("propaganda", {{"n_min", 0.2}, {"x_min", 0.1}}));
  s.solved(floored("awareness", {{"n_min", "max"}}));
  s.solved(floored("incentive", {{"n_min", 0.5}}));
  {  // A floor warm-started from a solved neighbour's control, multipliers and penalty.
    const ProblemSpec near = floored("propaganda", {{"n_min", 0.2}});
    const SolveResult r = solve(near);
    json doc = codec::to_json(near);
    doc["solver"]["initial_guess"] = {{"type", "values"},
                                      {"values", r.u},
                                      {"multipliers", r.constraints->multipliers},
                                      {"penalty", r.constraints->penalty}};
    doc["constraints"]["n_min"] = 0.21;
    s.solved(spec_of(doc));
    // The same start among a multi-start's, whose outcomes list each guess.
    doc["solver"]["starts"] = {doc["solver"]["initial_guess"], {{"type", "zero"}}};
    doc["solver"].erase("initial_guess");
    s.solved(spec_of(doc));
  }
  // Sensitivities of every problem (the incentive's C2 = 0: an elasticity null).
  for (const char* kind : {"incentive", "propaganda", "awareness"})
    s.solved(problem(kind, {{"iterations", 2}, {"sensitivities", true}}));
  // No continuation: empty arrays in after.
  ProblemSpec short_spec = problem("propaganda", {{"iterations", 1}});
  short_spec.after_horizon = 0;
  s.solved(short_spec);
  // Cancelled after its second iterate; a multi-start cancelled before its
  // later starts began (their J, theta and gradient_norm null).
  int calls = 0;
  SolveHooks cancel;
  cancel.on_iteration = [&](const IterationRecord&) { ++calls; };
  cancel.cancel_requested = [&] { return calls >= 2; };
  s.solved(problem("awareness", {{"iterations", 10}}), cancel);
  bool done_one = false;
  SolveHooks cancel_starts;
  cancel_starts.on_start = [&](int, const StartOutcome&) { done_one = true; };
  cancel_starts.cancel_requested = [&] { return done_one; };
  s.solved(problem("incentive",
                   {{"iterations", 2},
                    {"starts", {{{"type", "zero"}}, {{"type", "constant"}, {"value", 0.5}}}},
                    {"threads", 1}}),
           cancel_starts);
  // The auto fallback to logit (a restart), and in plain coordinates a
  // breakdown at u_0 (no iterate: J null, empty arrays).
  ProblemSpec corner = default_spec(ProblemKind::incentive);
  corner.game.A0 = {6, 4, 3, 3};
  corner.initial = {0.5, 0.3, 0.3};
  corner.horizon = 200;
  corner.solver.iterations = 10;
  s.solved(corner);
  corner.solver.coordinates = Coordinates::plain;
  s.solved(corner);
  // A breakdown after an iterate (tests/cli/exit_codes.sh's).
  s.solved(spec_of({{"problem", "incentive"},
                    {"game", {{"A0", {5, 3.5, 3, 3}}}},
                    {"initial", {{"x", 0.5}, {"n", 0.3}}},
                    {"horizon", 500},
                    {"solver",
                     {{"iterations", 30},
                      {"coordinates", "plain"},
                      {"initial_guess", {{"type", "constant"}, {"value", -0.5}}}}}}));

  // Simulations: each model, uncontrolled and under each problem's control.
  auto simulation = [&](const char* model, json control) {
    json doc = {{"model", model},
                {"game", {{"A0", {4.5, 4, 3, 3}}}},
                {"initial", {{"x", 0.5}, {"n", 0.3}}},
                {"horizon", 1}};
    if (std::string(model) == "opinion") doc["initial"]["o"] = 0.3;
    if (!control.is_null()) doc["control"] = std::move(control);
    const SimulationSpec spec = codec::parse_simulation(doc);
    s.add("SimulationResult", codec::to_json(simulate(spec), codec::provenance(spec)));
    s.add("SimulationSpec", codec::to_json(spec));
  };
  const json u = std::vector<double>(100, 0.2);
  simulation("game", nullptr);
  simulation("opinion", nullptr);
  simulation("game", {{"problem", "incentive"}, {"target", "S1"}, {"values", u}});
  simulation("opinion", {{"problem", "propaganda"}, {"values", u}});
  simulation("opinion", {{"problem", "awareness"}, {"values", u}});

  // A game in every regime (SPEC section 4), and an A1 that warns.
  for (const json& a0 :
       {json{4.5, 4, 3, 3}, json{7, 4, 3, 3}, json{5, 1, 3, 3}, json{2, 1, 3, 3}, json{2, 4, 3, 3},
        json{4, 2, 3, 3}, json{3, 3, 3, 3}, json{6, 0, 3, 3}, json{1, 0.5, 3, 3},
        json{2, 3.5, 3, 3}, json{3.5, 1, 3, 3}, json{2.5, 5, 3, 3}}) {
    const Game g = codec::parse_regime({{"game", {{"A0", a0}}}});
    s.add("RegimeResult", codec::regime_result(g));
    s.add("Regime", codec::to_json(classify(g)));
  }
  s.add("RegimeResult", codec::regime_result(codec::parse_regime(
                            {{"game", {{"A0", {4.5, 4, 3, 3}}, {"A1", {6, 1, 3, 2}}}}})));

  // Requests in every form each takes (the parser accepts each first).
  const json regime_requests = {{{"game",
                                  {{"A0", {7, 4, 3, 3}},
                                   {"A1", {3, 1, 6, 2}},
                                   {"theta", 0.5},
                                   {"gamma", 0.5},
                                   {"epsilon", 1}}}},
                                {{"preset", "fig3-v2"}},
                                {{"preset", "fig2a"}, {"overrides", {{"game", {{"theta", 0.7}}}}}},
                                find_preset("fig4a")->spec,
                                find_preset("fig3-otoc")->spec};
  for (const json& r : regime_requests) {
    codec::parse_regime(r);
    s.add("RegimeRequest", r);
  }
  for (const json& r : {json{{"preset", "fig4a"}, {"overrides", {{"solver", {{"iterations", 2}}}}}},
                        find_preset("fig2b")->spec}) {
    codec::parse_problem(r);
    s.add("ProblemRequest", r);
  }
  for (const json& r : {json{{"preset", "fig3-otoc"}, {"overrides", {{"horizon", 10}}}},
                        find_preset("fig3-toc1")->spec}) {
    codec::parse_simulation(r);
    s.add("SimulationRequest", r);
  }

  s.add("Defaults", codec::defaults());
  for (const Preset& p : presets()) {
    s.add(p.kind == "solve" ? "ProblemSpec" : "SimulationSpec", p.spec);
    s.add(p.kind == "solve" ? "SolvePreset" : "SimulatePreset", {{"preset", p.name}});
  }

  // Sweeps: every axis kind, grid and zip, keep summary and full; rows that
  // succeed, rows that fail, rows with their result; the table of them.
  const json sweeps = {
      {{"base", {{"preset", "fig4a"}, {"overrides", {{"horizon", 2}, {"after_horizon", 0}}}}},
       {"axes",
        {{{"path", "/objective/C2"}, {"logspace", {0.1, 1, 2}}},
         {{"path", "/game/theta"}, {"linspace", {0.4, 0.6, 2}}}}}},
      {{"base",
        {{"problem", "incentive"},
         {"game", {{"A0", {4.5, 4, 3, 3}}}},
         {"initial", {{"x", 0.5}, {"n", 0.3}}},
         {"horizon", 2},
         {"solver", {{"iterations", 2}}}}},
       {"axes",
        {{{"path", "/solver/initial_guess"},
          {"values", {{{"type", "zero"}}, {{"type", "constant"}, {"value", 0.5}}}}},
         {{"path", "/game/A0/0"}, {"values", {4.5, 5}}}}},
       {"mode", "zip"},
       {"keep", "full"}},
      // Chains of two: each second point continued, kept if its J is larger.
      {{"base", {{"preset", "fig4a"}, {"overrides", {{"horizon", 2}, {"after_horizon", 0}}}}},
       {"axes",
        {{{"path", "/objective/C2"}, {"logspace", {0.1, 1, 2}}},
         {{"path", "/game/theta"}, {"linspace", {0.4, 0.6, 2}}}}},
       {"warm_start", "both"}}};
  for (const json& doc : sweeps) {
    const codec::Sweep sweep = codec::parse_sweep(doc);
    s.add("SweepDocument", doc);
    s.add("SweepDocument", codec::to_json(sweep));
    std::vector<ordered_json> rows;
    std::optional<InitialGuess> start;
    for (std::size_t i = 0; i < sweep.points(); ++i) {
      codec::SolvedPoint p = codec::solve_point(sweep, i, {}, 0, {}, start);
      start = p.next;
      rows.push_back(p.row);
      if (p.result) {
        ordered_json line = p.row;  // as otoc sweep writes keep = full
        line["result"] = *p.result;
        s.add("SweepRow", line);
      }
    }
    rows.push_back(codec::point_row(sweep, 0, {std::nullopt, "numerical breakdown: x"}));
    for (const ordered_json& row : rows) s.add("SweepRow", row);
    s.add("SweepTable", codec::point_table(codec::point_columns(sweep), rows));
  }
  return s.all;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  try {
    if (mode == "schema")
      std::cout << codec::schema_bundle().dump(1) << "\n";
    else if (mode == "parse")
      std::cout << parse_cases(read_stdin()).dump() << "\n";
    else if (mode == "canonical")
      std::cout << canonical(read_stdin()).dump() << "\n";
    else if (mode == "jcs") {
      json texts = json::array();
      for (const json& v : read_stdin()) texts.push_back(codec::canonical_text(v));
      std::cout << texts.dump() << "\n";
    } else if (mode == "samples")
      std::cout << samples().dump() << "\n";
    else
      throw std::invalid_argument("usage: codec_tool schema|parse|canonical|jcs|samples");
  } catch (const std::exception& e) {
    std::cerr << "codec_tool: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
