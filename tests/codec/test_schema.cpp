// The codec's schema tables, provenance and preset requests, in C++; the
// schemas against the documents are tests/codec/test_schemas.py's.
#include <doctest/doctest.h>

#include "helpers.hpp"
#include "otoc/codec/provenance.hpp"
#include "otoc/codec/schema.hpp"
#include "otoc/codec/sweep.hpp"
#include "otoc/summary.hpp"

using namespace otoc;
using nlohmann::json;

namespace {

std::vector<FieldError> errors_of(auto parse, const json& doc) {
  try {
    parse(doc);
  } catch (const InvalidSpec& e) {
    return e.errors();
  }
  return {};
}

}  // namespace

TEST_CASE("bounds: one table, read by the validator and stated by the schema") {
  const Bound* alpha = field_bound(ProblemKind::incentive, "/solver/alpha");
  REQUIRE(alpha);
  CHECK(alpha->message() == "must be in the open interval (0, 1)");
  CHECK(!alpha->admits(0));
  CHECK(alpha->admits(0.5));
  CHECK(!alpha->admits(1));
  // Per problem: C2 may be 0 for the incentive only; gamma is the opinion model's.
  CHECK(field_bound(ProblemKind::incentive, "/objective/C2")->admits(0));
  CHECK(!field_bound(ProblemKind::awareness, "/objective/C2")->admits(0));
  CHECK(field_bound(ProblemKind::incentive, "/game/gamma") == nullptr);
  CHECK(field_bound(ProblemKind::propaganda, "/game/gamma")->message() ==
        "must be a finite number > 0");
  CHECK(field_bound(ModelKind::game, "/dt") != nullptr);
  CHECK(field_bound(ProblemKind::incentive, "/dt") == nullptr);  // a solve's dt is solver.dt
  const Bound* threads = field_bound(ProblemKind::propaganda, "/solver/threads");
  CHECK(threads->message() == "must be an integer in [0, 256] (0: one per hardware thread)");
  CHECK(!threads->admits(2.5));
  CHECK(field_bound(ProblemKind::propaganda, "/solver/lbfgsb/max_evaluations")->message() ==
        "must be an integer in [1, 1000000]");
  CHECK(control_bound(ProblemKind::awareness, 1).message() == "must be a finite number >= 0");
  CHECK(control_bound(ProblemKind::incentive, 2).admits(-2));
  CHECK(!takes_guess(ProblemKind::awareness, GuessKind::sign_feedback));

  // The schema states the same numbers: exclusiveMinimum 0 for theta, an
  // integer range for iterations, and the awareness control's minimum 0.
  const auto all = codec::schemas();
  const json& incentive = all.at("IncentiveSpec");
  CHECK(incentive["properties"]["game"]["properties"]["theta"]["exclusiveMinimum"] == 0);
  CHECK(incentive["properties"]["objective"]["properties"]["C2"]["minimum"] == 0);
  const json& iterations = incentive["properties"]["solver"]["properties"]["iterations"];
  CHECK(iterations["type"] == "integer");
  CHECK(iterations["maximum"] == kMaxIterations);
  CHECK(iterations["default"] == 40);
  CHECK(!incentive["properties"]["game"]["properties"]["gamma"].contains("exclusiveMinimum"));
  const json& awareness = all.at("AwarenessSpec");
  CHECK(awareness["properties"]["control"]["properties"].empty());  // takes {} and nothing in it
  CHECK(awareness["properties"]["horizon"]["default"] == 50);
  const json guesses = awareness["properties"]["solver"]["properties"]["initial_guess"]["oneOf"];
  CHECK(guesses.size() == 3);  // no sign_feedback
  for (const json& g : guesses)
    if (g["properties"]["type"]["const"] == "constant")
      CHECK(g["properties"]["value"]["minimum"] == 0);
}

TEST_CASE("schemas: references name the components, every enum from the name tables") {
  const auto all = codec::schemas();
  for (const char* name :
       {"ProblemSpec", "ProblemRequest", "SimulationRequest", "RegimeRequest", "SweepDocument",
        "SolveResult", "SolveSummary", "SweepRow", "SweepTable", "SweepCsv", "SimulationResult",
        "RegimeResult", "Defaults", "FieldErrors", "Iterate", "SolveStats", "StartOutcome"})
    CHECK_MESSAGE(all.count(name), name);
  CHECK(all.at("ProblemRequest")["oneOf"][0]["$ref"] == "#/components/schemas/ProblemSpec");
  CHECK(all.at("ProblemSpec")["discriminator"]["mapping"]["awareness"] ==
        "#/components/schemas/AwarenessSpec");
  CHECK(codec::schemas("#/x/")["SolveResult"]["properties"]["stats"]["$ref"] == "#/x/SolveStats");
  const json status = all.at("SolveResult")["properties"]["status"]["enum"];
  REQUIRE(status.size() == std::size(kSolveStatuses));
  for (std::size_t i = 0; i < status.size(); ++i) CHECK(status[i] == name(kSolveStatuses[i]));
  // Always there: required. Only sometimes: described, not required.
  const json required = all.at("SolveResult")["required"];
  for (const char* key :
       {"J", "theta", "status", "history", "trajectory", "after", "stats", "warnings",
        "gradient_norm", "convergence", "convergence_reason", "iterations_done", "coordinates",
        "otoc_version", "otoc_commit", "spec_sha256"})
    CHECK_MESSAGE(std::find(required.begin(), required.end(), key) != required.end(), key);
  for (const char* key : {"starts", "switching_times", "breakdown"}) {
    CHECK(std::find(required.begin(), required.end(), key) == required.end());
    CHECK(all.at("SolveResult")["properties"].contains(key));
  }
  CHECK(codec::schema_bundle()["$schema"] == "https://json-schema.org/draft/2020-12/schema");
}

TEST_CASE("defaults: the required pointers come from the tables") {
  CHECK(codec::defaults()["required"] == json({"/problem", "/game/A0", "/initial"}));
}

TEST_CASE("the preset form: an error names the member of the request") {
  auto pointers = [](auto parse, const json& doc) {
    std::vector<std::string> out;
    for (const auto& e : errors_of(parse, doc)) out.push_back(e.pointer);
    return out;
  };
  using V = std::vector<std::string>;
  const auto problem = [](const json& d) { return codec::parse_problem(d); };
  CHECK(pointers(problem, {{"preset", "fig4a"}, {"overrides", {{"game", {{"theta", -1}}}}}}) ==
        V{"/overrides/game/theta"});
  CHECK(pointers(problem,
                 {{"preset", "fig4a"}, {"overrides", {{"game", {{"A0", {1, 2, "x", 4}}}}}}}) ==
        V{"/overrides/game/A0/2"});
  CHECK(pointers(problem, {{"preset", "fig4a"}, {"overrides", {{"initial", nullptr}}}}) ==
        V{"/overrides/initial"});
  // A preset's own field the overrides made invalid: the overrides, naming it.
  const auto dt =
      errors_of(problem, {{"preset", "fig4a"}, {"overrides", {{"solver", {{"dt", 0.3}}}}}});
  REQUIRE(!dt.empty());
  CHECK(dt[0].pointer == "/overrides");
  CHECK(dt[0].message ==
        "the preset's /horizon must be a whole multiple of dt (with these overrides)");
  CHECK(pointers(problem, {{"preset", "fig3-v2"}}) == V{"/preset"});
  // The preset's numbers bit for bit, through either path.
  const json overrides = {{"solver", {{"iterations", 3}}}};
  CHECK(codec::to_json(codec::parse_problem({{"preset", "fig4a"}, {"overrides", overrides}})) ==
        codec::to_json(codec::parse_problem(
            codec::expand_preset({{"preset", "fig4a"}, {"overrides", overrides}}, "solve"))));
  // Simulations, sweeps' bases and regime requests alike.
  const auto simulation = [](const json& d) { return codec::parse_simulation(d); };
  CHECK(pointers(simulation, {{"preset", "fig3-v2"}, {"overrides", {{"dt", -1}}}}) ==
        V{"/overrides/dt"});
  const auto sweep = [](const json& d) { return codec::parse_sweep(d); };
  CHECK(pointers(sweep, {{"base", {{"preset", "fig4a"}, {"overrides", {{"horizon", -1}}}}},
                         {"axes", {{{"path", "/game/theta"}, {"values", {0.5}}}}}}) ==
        V{"/base/overrides/horizon"});
  CHECK(classify(codec::parse_regime({{"preset", "fig5b"}})).label == "OTOC");
  CHECK(classify(codec::parse_regime({{"preset", "fig3-toc1"}})).label == "TOC1");
  const auto regime = [](const json& d) { return codec::parse_regime(d); };
  CHECK(pointers(regime, {{"preset", "fig2a"}, {"overrides", {{"game", {{"theta", 0}}}}}}) ==
        V{"/overrides/game/theta"});
  CHECK(pointers(regime, {{"preset", "nope"}}) == V{"/preset"});
}

TEST_CASE("provenance: the version, the commit and the solved spec's SHA-256") {
  // FIPS 180-2's example, so that the digest is SHA-256 and its hex lower case.
  CHECK(codec::sha256_hex("abc") ==
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  CHECK(std::string(codec::version()) == "0.2.0");
  CHECK(!std::string(codec::commit()).empty());
  const ProblemSpec spec = test::preset_spec("fig4a");
  const codec::Provenance p = codec::provenance(spec);
  CHECK(p.spec_sha256 == codec::sha256_hex(codec::canonical_text(codec::to_json(spec))));
  // The spec as solved: a minimal spec and the same spec with its defaults
  // written out, or 2 written as 2.0, hash alike; any change of value does not.
  json minimal = {{"problem", "propaganda"},
                  {"game", {{"A0", {4.5, 4, 3, 3}}}},
                  {"initial", {{"x", 0.5}, {"n", 0.3}, {"o", 0.3}}}};
  const ProblemSpec m = codec::parse_problem(minimal);
  CHECK(codec::provenance(codec::parse_problem(codec::to_json(m))).spec_sha256 ==
        codec::provenance(m).spec_sha256);
  minimal["horizon"] = 50.0;
  CHECK(codec::provenance(codec::parse_problem(minimal)).spec_sha256 ==
        codec::provenance(m).spec_sha256);
  minimal["horizon"] = 40;
  CHECK(codec::provenance(codec::parse_problem(minimal)).spec_sha256 !=
        codec::provenance(m).spec_sha256);
  // Results, summaries and rows carry it.
  ProblemSpec short_spec = spec;
  short_spec.solver.iterations = 1;
  short_spec.horizon = 1;
  short_spec.after_horizon = 0;
  const SolveResult r = solve(short_spec);
  const codec::Provenance q = codec::provenance(short_spec);
  const json result = codec::to_json(r, q);
  CHECK(result["otoc_version"] == codec::version());
  CHECK(result["otoc_commit"] == codec::commit());
  CHECK(result["spec_sha256"] == q.spec_sha256);
  CHECK(codec::to_json(summarise(short_spec, r), q)["spec_sha256"] == q.spec_sha256);
  CHECK(codec::parse_provenance(result).spec_sha256 == q.spec_sha256);
  const codec::Sweep sweep =
      codec::parse_sweep({{"base", codec::to_json(short_spec)},
                          {"axes", {{{"path", "/game/theta"}, {"values", {0.5, 0.7}}}}}});
  const auto columns = codec::point_columns(sweep);
  CHECK(std::vector<std::string>(columns.end() - 3, columns.end()) ==
        std::vector<std::string>{"otoc_version", "otoc_commit", "spec_sha256"});
  const auto row = codec::solve_point(sweep, 1).row;
  CHECK(row["spec_sha256"] ==
        codec::provenance(codec::parse_problem(sweep.point_spec(1))).spec_sha256);
  CHECK(row["spec_sha256"] != codec::solve_point(sweep, 0).row["spec_sha256"]);
  const auto failed = codec::point_row(sweep, 1, {std::nullopt, "lost"});
  CHECK(failed["spec_sha256"] == row["spec_sha256"]);
}

TEST_CASE("canonical text: RFC 8785's numbers and key order") {
  // RFC 8785 section 3.2.2.3's numbers (as IEEE 754 doubles) and 3.2.3's sort.
  CHECK(codec::canonical_text(json::parse("[333333333.33333329, 1E30, 4.50, 2e-3, "
                                          "0.000000000000000000000000001, -0, 1e21, 1e-7, 1e-6, "
                                          "100, 12345678901234567890]")) ==
        "[333333333.3333333,1e+30,4.5,0.002,1e-27,0,1e+21,1e-7,0.000001,100,"
        "12345678901234567000]");
  const json keys = json::parse(
      R"({"\u20ac": 1, "\r": 2, "\ufb33": 3, "1": 4, "\ud83d\ude00": 5, "\u0080": 6, "\u00f6": 7})");
  CHECK(codec::canonical_text(keys) ==
        "{\"\\r\":2,\"1\":4,\"\u0080\":6,\"\u00f6\":7,\"\u20ac\":1,\"\U0001F600\":5,\"\ufb33\":3}");
  CHECK(codec::canonical_text({{"b", json::array()}, {"a", {{"c", nullptr}, {"b", true}}}}) ==
        R"({"a":{"b":true,"c":null},"b":[]})");
}

namespace {

// The parser's verdict on one document: its error pointers, empty if it took it.
std::vector<std::string> verdict(bool simulation, const json& doc) {
  std::vector<std::string> out;
  const auto parse = [&](const json& d) {
    if (simulation)
      codec::parse_simulation(d);
    else
      codec::parse_problem(d);
  };
  for (const auto& e : errors_of(parse, doc)) out.push_back(e.pointer);
  return out;
}

const json& resolve(const std::map<std::string, json>& all, const json& node) {
  if (node.contains("$ref")) {
    const std::string ref = node["$ref"];
    return all.at(ref.substr(ref.rfind('/') + 1));
  }
  return node;
}

// Every member the schema of a document describes with plain properties (an
// initial guess's variants are rejections.json's), with its pointer.
void leaves(const std::map<std::string, json>& all, const json& node, const std::string& at,
            std::vector<std::pair<std::string, json>>& out) {
  const json& s = resolve(all, node);
  out.emplace_back(at, s);
  if (s.contains("properties"))
    for (const auto& [key, sub] : s["properties"].items()) leaves(all, sub, at + "/" + key, out);
}

// A value the schema takes at a number it describes, away from its bounds.
double inside(const json& s) {
  const json lo = s.contains("minimum") ? s["minimum"] : s.value("exclusiveMinimum", json());
  const json hi = s.contains("maximum") ? s["maximum"] : s.value("exclusiveMaximum", json());
  if (lo.is_number() && hi.is_number()) {
    const double mid = (lo.get<double>() + hi.get<double>()) / 2;
    return s["type"] == "integer" ? std::floor(mid) : mid;
  }
  if (lo.is_number()) return lo.get<double>() + 1;
  if (hi.is_number()) return hi.get<double>() - 1;
  return -7.25;
}

}  // namespace

TEST_CASE("every table row: what the schema refuses the parser refuses, at its pointer") {
  // For each document the tables describe, each member the schema states: a
  // value of the wrong type, one just past each bound, a name outside an enum,
  // a missing required member and an unknown member are refused by the parser
  // at that member's pointer; a value inside the bounds and the stated default
  // are taken. So a row whose parsing and description part ways fails here.
  const auto all = codec::schemas();
  const json a0 = {4.5, 4, 3, 3};
  const std::vector<std::tuple<std::string, bool, json>> documents = {
      {"IncentiveSpec",
       false,
       {{"problem", "incentive"}, {"game", {{"A0", a0}}}, {"initial", {{"x", 0.5}, {"n", 0.3}}}}},
      {"PropagandaSpec",
       false,
       {{"problem", "propaganda"},
        {"game", {{"A0", a0}}},
        {"initial", {{"x", 0.5}, {"n", 0.3}, {"o", 0.3}}}}},
      {"AwarenessSpec",
       false,
       {{"problem", "awareness"},
        {"game", {{"A0", a0}}},
        {"initial", {{"x", 0.5}, {"n", 0.3}, {"o", 0.3}}}}},
      {"GameSimulationSpec",
       true,
       {{"model", "game"}, {"game", {{"A0", a0}}}, {"initial", {{"x", 0.5}, {"n", 0.3}}}}},
      {"OpinionSimulationSpec",
       true,
       {{"model", "opinion"},
        {"game", {{"A0", a0}}},
        {"initial", {{"x", 0.5}, {"n", 0.3}, {"o", 0.3}}}}},
  };
  // An optional object with required members of its own, as each member's
  // document holds it when the walk reaches inside, with what else the
  // document then needs: a game simulation's fixed control, one value per
  // grid interval of the default 300 / 0.01; a floor, which needs lbfgsb.
  struct Filler {
    std::string at;                                 // the object the walk reaches inside
    std::vector<std::pair<std::string, json>> set;  // what the document then holds
  };
  const Filler floor{"/constraints",
                     {{"/constraints", {{"n_min", 0.2}}}, {"/solver/method", "lbfgsb"}}};
  const std::map<std::string, std::vector<Filler>> fillers = {
      {"GameSimulationSpec",
       {{"/control",
         {{"/control",
           {{"problem", "incentive"}, {"values", std::vector<double>(30000, 0.25)}}}}}}},
      {"IncentiveSpec", {floor}},
      {"PropagandaSpec", {floor}},
      {"AwarenessSpec", {floor}}};
  std::string document;
  const auto filled = [&](json doc, const std::string& pointer) {
    if (const auto f = fillers.find(document); f != fillers.end())
      for (const auto& [at, set] : f->second)
        if (pointer.rfind(at + "/", 0) == 0 && !doc.contains(json::json_pointer(at)))
          for (const auto& [where, value] : set) doc[json::json_pointer(where)] = value;
    return doc;
  };
  using V = std::vector<std::string>;
  int members = 0, checks = 0;
  for (const auto& [name, simulation, base] : documents) {
    CAPTURE(name);
    document = name;
    REQUIRE(verdict(simulation, base).empty());
    std::vector<std::pair<std::string, json>> found;
    leaves(all, all.at(name), "", found);
    for (const auto& [pointer, s] : found) {
      CAPTURE(pointer);
      if (s.contains("const") || s.contains("oneOf")) continue;  // a discriminator; variants
      const json::json_pointer p(pointer.empty() ? "" : pointer);
      const auto with = [&](const json& value) {
        json doc = filled(base, pointer);
        doc[p] = value;
        ++checks;
        return verdict(simulation, doc);
      };
      const auto refused_at = [&](const json& value) {
        const V got = with(value);
        CHECK_MESSAGE(got == V{pointer}, "value " << value.dump());
      };
      const auto taken = [&](const json& value) {
        CHECK_MESSAGE(with(value).empty(), "value " << value.dump());
      };
      if (!pointer.empty()) ++members;
      if (s.contains("properties")) {
        if (s.value("additionalProperties", true) == false) {
          json doc = filled(base, pointer + "/no_such_member");
          if (!pointer.empty() && !doc.contains(p)) doc[p] = json::object();
          doc[p]["no_such_member"] = 1;
          ++checks;
          CHECK(verdict(simulation, doc) == V{pointer + "/no_such_member"});
        }
        if (!pointer.empty()) refused_at(3);
        for (const std::string key : s.value("required", json::array())) {
          if (s["properties"][key].contains("const")) continue;
          json doc = filled(base, pointer + "/" + key);
          if (!doc.contains(p)) continue;  // an optional object without required members
          doc[p].erase(key);
          ++checks;
          CHECK_MESSAGE(verdict(simulation, doc) == V{pointer + "/" + key}, "without " << key);
        }
        continue;
      }
      if (s.contains("enum")) {
        refused_at("no_such_name");
        refused_at(1);
        for (const json& e : s["enum"]) taken(e);
      } else if (s["type"] == "array") {
        refused_at("x");
        // An element the items schema takes: a number, or the zero initial guess.
        const json item = resolve(all, s["items"]).value("type", "") == "number"
                              ? json(1.5)
                              : json({{"type", "zero"}});
        const std::size_t n = s.value("minItems", std::size_t{1});
        if (s.contains("minItems")) refused_at(json::array_t(n - 1, item));
        if (s.contains("maxItems"))
          refused_at(json::array_t(s["maxItems"].get<std::size_t>() + 1, item));
        if (s.contains("minItems")) taken(json::array_t(n, item));
        json bad = json::array_t(n, item);
        bad[n - 1] = "x";
        CHECK(with(bad) == V{pointer + "/" + std::to_string(n - 1)});
      } else if (s["type"] == "number" || s["type"] == "integer") {
        const bool integer = s["type"] == "integer";
        refused_at("1");
        refused_at(nullptr);
        if (integer) refused_at(inside(s) + 0.5);
        const double step = integer ? 1 : 0;
        const auto below = [&](double v) { return integer ? v - step : std::nextafter(v, -1e308); };
        const auto above = [&](double v) { return integer ? v + step : std::nextafter(v, 1e308); };
        if (s.contains("minimum")) refused_at(below(s["minimum"].get<double>()));
        if (s.contains("exclusiveMinimum")) refused_at(s["exclusiveMinimum"].get<double>());
        if (s.contains("maximum")) refused_at(above(s["maximum"].get<double>()));
        if (s.contains("exclusiveMaximum")) refused_at(s["exclusiveMaximum"].get<double>());
        taken(integer ? json(static_cast<long>(inside(s))) : json(inside(s)));
      } else if (s["type"] == "boolean") {
        refused_at("true");
        refused_at(1);
        refused_at(nullptr);
        taken(true);
        taken(false);
      } else {
        FAIL("a member of a kind this test does not know: " << s.dump());
      }
      if (s.contains("default")) taken(s["default"]);
    }
  }
  // So that a table the walk stopped reading cannot pass: 5 documents of
  // about 25 members each.
  CHECK(members > 100);
  MESSAGE(members << " members, " << checks << " documents parsed");
}
