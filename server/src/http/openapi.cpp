// OpenAPI 3.1 description of the API. The operations and the service's own
// bodies (jobs, sweeps, health, nodes) are openapi.json, next to the routes; every
// spec, result, summary, table and error the codec reads or writes is the
// codec's own JSON Schema (codec/schema.hpp), made from the tables its parsers
// and serialisers use. The server tests validate every response they get
// against this document. Paths are relative to the server URL, which is the
// API prefix (filled in below from api_paths.hpp).
#include <algorithm>
#include <set>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "api_paths.hpp"
#include "controllers.hpp"
#include "otoc/codec/provenance.hpp"
#include "otoc/codec/schema.hpp"

namespace otoc::server {

extern const char* const kOpenApiDocument;  // openapi.json, compiled in

namespace {

using nlohmann::json;

json header(const char* type, const char* description) {
  return {{"schema", {{"type", type}}}, {"description", description}};
}

json problem_with(const char* description, const json& headers) {
  return {
      {"description", description},
      {"headers", headers},
      {"content",
       {{"application/problem+json", {{"schema", {{"$ref", "#/components/schemas/Problem"}}}}}}}};
}

// The answers every operation can get from the HTTP layer, whatever its
// route: added here rather than repeated by hand on each.
void add_protocol_answers(json& d) {
  auto& comp = d["components"];
  comp["headers"] = {
      {"Retry-After", header("integer", "Seconds to wait before trying again.")},
      {"Idempotent-Replayed",
       header("string", "\"true\" when the answer is the earlier one for this Idempotency-Key.")},
      {"WWW-Authenticate", header("string", "Bearer: the token scheme this server wants.")},
      {"Allow", header("string", "The methods the route takes.")}};
  comp["responses"]["Unauthorized"] =
      problem_with("Missing or wrong bearer token.",
                   {{"WWW-Authenticate", {{"$ref", "#/components/headers/WWW-Authenticate"}}}});
  comp["responses"]["MethodNotAllowed"] =
      problem_with("The route exists but not with this method.",
                   {{"Allow", {{"$ref", "#/components/headers/Allow"}}}});
  comp["responses"]["Unavailable"] =
      problem_with("Too many connections or event streams, queue full, or shutting down.",
                   {{"Retry-After", {{"$ref", "#/components/headers/Retry-After"}}}});
  const json error = {{"$ref", "#/components/responses/Error"}};
  for (auto& [path, item] : d["paths"].items()) {
    for (auto& [method, op] : item.items()) {
      if (!op.is_object() || !op.contains("responses")) continue;
      auto& r = op["responses"];
      r["400"] = r.value("400", error);  // a bad Host, framing or query
      r["401"] = {{"$ref", "#/components/responses/Unauthorized"}};
      r["405"] = {{"$ref", "#/components/responses/MethodNotAllowed"}};
      r["408"] = error;  // headers and body not in within --request-timeout
      r["414"] = error;  // request line over 8 KiB
      if (!r.contains("503")) r["503"] = {{"$ref", "#/components/responses/Unavailable"}};
      if (method == "post") {
        for (const char* code : {"411", "413", "415"}) r[code] = error;
        if (r.contains("202"))
          r["202"]["headers"]["Idempotent-Replayed"] = {
              {"$ref", "#/components/headers/Idempotent-Replayed"}};
      }
      if (r.contains("409") && r["409"].contains("$ref"))
        r["409"] = problem_with("Not finished yet (Retry-After), or cancelled before it ran.",
                                {{"Retry-After", {{"$ref", "#/components/headers/Retry-After"}}}});
    }
  }
  auto& status = d["paths"]["/jobs/{id}"]["get"]["responses"]["200"];
  status["headers"]["Retry-After"] = {{"$ref", "#/components/headers/Retry-After"}};
}

void collect_refs(const json& node, std::set<std::string>& out) {
  if (node.is_object()) {
    for (const auto& [key, value] : node.items()) {
      if (key == "$ref" && value.is_string()) out.insert(value.get<std::string>());
      collect_refs(value, out);
    }
  } else if (node.is_array()) {
    for (const auto& value : node) collect_refs(value, out);
  }
}

void not_required(json& schema, const char* key) {
  auto& required = schema["required"];
  required.erase(std::remove(required.begin(), required.end(), key), required.end());
}

// The codec's schemas as components, those the document reaches: what the
// codec also writes elsewhere (the CLI's documents) is left out, so that no
// component goes unused.
void add_codec_schemas(json& d) {
  const std::string prefix = "#/components/schemas/";
  auto codec = codec::schemas(prefix);
  json& schemas = d["components"]["schemas"];
  for (const auto& [name, schema] : codec)
    if (schemas.contains(name)) throw std::logic_error("openapi: two schemas named " + name);
  for (const char* name : {"JobSummary", "SolveResultPart", "LegacySolveResult"})
    if (codec.count(name))
      throw std::logic_error(std::string("openapi: two schemas named ") + name);
  std::set<std::string> reached, seen;
  collect_refs(d, reached);
  while (reached != seen) {
    seen = reached;
    for (const auto& ref : seen)
      if (ref.rfind(prefix, 0) == 0)
        if (auto it = codec.find(ref.substr(prefix.size())); it != codec.end())
          collect_refs(it->second, reached);
  }
  // A job's summary is the solve's, with what a job adds; its provenance is
  // its result's.
  json job = codec.at("SolveSummary");
  job["description"] =
      "A job's solve in figures: the solve's summary (SolveSummary, as a sweep's rows have it), "
      "what was integrated and the K requested. Its provenance is in the result.";
  for (const char* key : {"otoc_version", "otoc_commit", "spec_sha256"}) {
    job["properties"].erase(key);
    not_required(job, key);
  }
  // Jobs solved by otoc 0.1.0 before it kept gradient_norm have none, and
  // none is made up for them.
  job["properties"]["gradient_norm"] = {
      {"type", {"number", "null"}},
      {"description",
       "Its gradient_norm (see the result's); null for a job solved by otoc 0.1.0 before it "
       "kept gradient_norm, where it is not known."}};
  job["properties"]["coordinates"] = {{"enum", {"plain", "logit"}},
                                      {"description", "What was integrated."}};
  job["properties"]["iterations"] = {
      {"type", "integer"}, {"minimum", 0}, {"description", "K requested (solver.iterations)."}};
  job["properties"]["breakdown"] = {
      {"type", "string"},
      {"description",
       "solver_status breakdown only: what broke down after the last sound iterate."}};
  job["required"].push_back("coordinates");
  job["required"].push_back("iterations");
  codec["JobSummary"] = std::move(job);
  auto& gradient = codec.at("SolveResult")["properties"]["gradient_norm"];
  gradient["description"] = gradient.value("description", "") +
                            " Also null in a job's result stored by otoc 0.1.0 before it kept "
                            "gradient_norm, where it is not known.";
  // What ?fields= or ?exclude= leave of a result: its members, J, theta and
  // status always among them.
  json part = codec.at("SolveResult");
  part["description"] =
      "A result with ?fields= or ?exclude=: the members chosen (J, theta and "
      "status always), each as in SolveResult.";
  part["required"] = {"J", "theta", "status"};
  // ?exclude= reaches inside (trajectory.lambda): no member of a part is required.
  for (auto& [key, member] : part["properties"].items()) member.erase("required");
  codec["SolveResultPart"] = std::move(part);
  // A result stored whole by otoc 0.1.0 is sent as it was stored. That
  // release wrote no provenance, and in its first form no gradient_norm,
  // convergence verdict or gradient passes; none of them can be filled in
  // truthfully on read (they need a solve, or would name today's build), so
  // they are optional in it, and described as such.
  json legacy = codec.at("SolveResult");
  legacy["description"] =
      "A job's result stored by otoc 0.1.0, sent as stored: a SolveResult without the provenance "
      "(otoc_version, otoc_commit, spec_sha256), which 0.1.0 never wrote, and possibly without "
      "gradient_norm, convergence, convergence_reason and stats.gradient_passes, which it did "
      "not always write. Every result solved by otoc 0.2.0 or later is a full SolveResult.";
  auto optional = [](json& schema, std::initializer_list<const char*> keys) {
    for (const char* key : keys) {
      not_required(schema, key);
      auto& member = schema["properties"][key];
      member["description"] =
          member.value("description", "") + " May be absent from a result stored by otoc 0.1.0.";
    }
  };
  optional(legacy, {"gradient_norm", "convergence", "convergence_reason", "otoc_version",
                    "otoc_commit", "spec_sha256"});
  json stats = codec.at("SolveStats");
  optional(stats, {"gradient_passes"});
  stats["description"] = legacy["properties"]["stats"].value("description", "");
  legacy["properties"]["stats"] = std::move(stats);
  codec["LegacySolveResult"] = std::move(legacy);
  for (auto& [name, schema] : codec)
    if (reached.count(prefix + name)) schemas[name] = std::move(schema);
  for (const auto& ref : reached)
    if (ref.rfind(prefix, 0) == 0 && !schemas.contains(ref.substr(prefix.size())))
      throw std::logic_error("openapi: no schema for " + ref);
}

}  // namespace

const std::string& openapi_document() {
  // Parsed once so that a typo in openapi.json fails loudly at first use, and served compact.
  static const std::string doc = [] {
    auto d = nlohmann::json::parse(kOpenApiDocument);
    d["servers"] = {{{"url", std::string(kApiPrefix)}}};
    // The contract's version is otoc's (CHANGELOG.md says what each changed).
    d["info"]["version"] = codec::version();
    d["info"]["x-otoc-commit"] = codec::commit();
    add_codec_schemas(d);
    add_protocol_answers(d);
    return d.dump();
  }();
  return doc;
}

}  // namespace otoc::server
