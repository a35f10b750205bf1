// The JSON Schemas (draft 2020-12, which OpenAPI 3.1 uses) of every document
// the codec reads and writes, made from the tables its parsers walk and its
// serialisers write, so that a schema cannot say other than the code does.
#pragma once

#include <map>
#include <string>

#include <nlohmann/json.hpp>

namespace otoc::codec {

// By name: the requests (ProblemSpec, ProblemRequest, SimulationRequest,
// RegimeRequest, SweepDocument, ...) and what otoc writes (SolveResult,
// SolveSummary, SweepRow, SweepTable, SimulationResult, RegimeResult,
// Defaults, FieldErrors, ...). A reference to another is ref_prefix + name,
// so that the OpenAPI document can take them as components/schemas.
std::map<std::string, nlohmann::json> schemas(
    const std::string& ref_prefix = "#/components/schemas/");

// One standalone JSON Schema document with every schema under $defs, for a
// validator or a code generator.
nlohmann::json schema_bundle();

}  // namespace otoc::codec
