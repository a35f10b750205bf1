// The schema document: the spec schemas (specs.cpp), the results' and the
// sweeps' (results.cpp, sweep.cpp), and the requests made of them.
#include "otoc/codec/schema.hpp"

#include "members.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/codec/provenance.hpp"
#include "results.hpp"
#include "specs.hpp"

namespace otoc::codec {
namespace {

using detail::ref;
using nlohmann::json;

std::string title_case(const char* s) {
  std::string t = s;
  if (!t.empty()) t[0] = static_cast<char>(t[0] - 'a' + 'A');
  return t;
}

// {"oneOf": [...]} over named schemas, discriminated by `property`.
json one_of(const std::vector<std::pair<std::string, std::string>>& value_and_name,
            const char* property, const char* description) {
  json variants = json::array();
  json mapping = json::object();
  for (const auto& [value, name] : value_and_name) {
    variants.push_back(ref(name));
    mapping[value] = "#/$defs/" + name;
  }
  return {{"description", description},
          {"oneOf", variants},
          {"discriminator", {{"propertyName", property}, {"mapping", mapping}}}};
}

// {"preset": NAME, "overrides": {...}} for presets of `kind` ("" any).
json preset_request(const std::string& kind) {
  std::vector<std::string> names;
  for (const Preset& p : presets())
    if (kind.empty() || p.kind == kind) names.push_back(p.name);
  return {{"type", "object"},
          {"description", kind.empty() ? "A preset of either kind, with overrides."
                                       : "A " + kind + " preset's spec, with overrides."},
          {"properties",
           {{"preset", {{"enum", names}, {"description", "The preset's name (GET /presets)."}}},
            {"overrides",
             {{"type", "object"},
              {"additionalProperties", true},  // any member of the spec: typed clients take it
              {"description",
               "A JSON merge patch (RFC 7386) of the preset's spec: members given "
               "replace the preset's, objects merge, null removes a member. An error "
               "it makes is named under /overrides."}}}}},
          {"required", {"preset"}},
          {"additionalProperties", false}};
}

json all_schemas() {
  json defs = json::object();
  std::vector<std::pair<std::string, std::string>> problems, models;
  for (ProblemKind p : kProblemKinds) {
    const std::string schema_name = title_case(name(p)) + "Spec";
    defs[schema_name] = detail::problem_spec_schema(p);
    problems.emplace_back(name(p), schema_name);
  }
  defs["ProblemSpec"] = one_of(problems, "problem", "A problem spec (SPEC section 5).");
  for (ModelKind m : kModelKinds) {
    const std::string schema_name = title_case(name(m)) + "SimulationSpec";
    defs[schema_name] = detail::simulation_spec_schema(m);
    models.emplace_back(name(m), schema_name);
  }
  defs["SimulationSpec"] = one_of(models, "model", "A simulation spec (SPEC section 5).");
  defs["SolvePreset"] = preset_request("solve");
  defs["SimulatePreset"] = preset_request("simulate");
  defs["AnyPreset"] = preset_request("");
  defs["ProblemRequest"] = {{"description", "A problem spec, or a solve preset with overrides."},
                            {"oneOf", {ref("ProblemSpec"), ref("SolvePreset")}}};
  defs["SimulationRequest"] = {
      {"description", "A simulation spec, or a simulate preset with overrides."},
      {"oneOf", {ref("SimulationSpec"), ref("SimulatePreset")}}};
  json game = detail::regime_game_schema();
  game["title"] = "game";
  defs["RegimeRequest"] = {
      {"description",
       "A game to classify: {\"game\": {...}}, or any problem or simulation spec, "
       "or a preset of either kind."},
      {"oneOf", {game, ref("ProblemSpec"), ref("SimulationSpec"), ref("AnyPreset")}}};

  json problem_defaults = {{"type", "object"}, {"additionalProperties", false}};
  for (const auto& [value, schema_name] : problems) {
    problem_defaults["properties"][value] = ref(schema_name);
    problem_defaults["required"].push_back(value);
  }
  json simulation_defaults = {{"type", "object"}, {"additionalProperties", false}};
  for (const auto& [value, schema_name] : models) {
    simulation_defaults["properties"][value] = ref(schema_name);
    simulation_defaults["required"].push_back(value);
  }
  // As a problem spec's solver takes them.
  const json& solver_schema = defs[problems.front().second]["properties"]["solver"]["properties"];
  const json lbfgsb_schema = solver_schema.at("lbfgsb"),
             threads_schema = solver_schema.at("threads");
  defs["Defaults"] = {
      {"type", "object"},
      {"description",
       "Every default, for a blank form: each problem's and each model's spec "
       "with its defaults (A0 and the initial state zeros and halves), and the "
       "pointers a spec must give."},
      {"properties",
       {{"problems", problem_defaults},
        {"simulations", simulation_defaults},
        {"solver",
         {{"type", "object"},
          {"description",
           "solver's members a spec has only with a method or with starts, and their "
           "defaults: lbfgsb's settings (method lbfgsb) and threads (starts)."},
          {"properties", {{"lbfgsb", lbfgsb_schema}, {"threads", threads_schema}}},
          {"required", {"lbfgsb", "threads"}},
          {"additionalProperties", false}}},
        {"required",
         {{"type", "array"},
          {"items", {{"type", "string"}}},
          {"description", "Pointers with no default: /problem, /game/A0, /initial."}}}}},
      {"required", {"problems", "simulations", "solver", "required"}},
      {"additionalProperties", false}};

  detail::add_result_schemas(defs);
  detail::add_sweep_schemas(defs);
  return defs;
}

// Every "$ref" and discriminator mapping from "#/$defs/" to `prefix`.
void rebase(json& j, const std::string& prefix) {
  static const std::string from = "#/$defs/";
  auto moved = [&](const json& v) {
    const std::string s = v.get<std::string>();
    return s.rfind(from, 0) == 0 ? prefix + s.substr(from.size()) : s;
  };
  if (j.is_object()) {
    for (auto& [key, value] : j.items()) {
      if (key == "$ref" && value.is_string()) {
        value = moved(value);
      } else if (key == "mapping" && value.is_object()) {
        for (auto& [k, v] : value.items()) v = moved(v);
      } else {
        rebase(value, prefix);
      }
    }
  } else if (j.is_array()) {
    for (auto& v : j) rebase(v, prefix);
  }
}

}  // namespace

std::map<std::string, json> schemas(const std::string& ref_prefix) {
  json defs = all_schemas();
  rebase(defs, ref_prefix);
  std::map<std::string, json> out;
  for (auto& [name, schema] : defs.items()) out.emplace(name, std::move(schema));
  return out;
}

json schema_bundle() {
  json bundle = {{"$schema", "https://json-schema.org/draft/2020-12/schema"},
                 {"$id", "https://otoc.invalid/schema/" + std::string(version())},
                 {"title", "otoc's JSON documents, version " + std::string(version())},
                 {"$defs", all_schemas()}};
  return bundle;
}

}  // namespace otoc::codec
