// The JSON Schemas of the spec documents, made from the tables the parsers
// walk (specs.cpp); schema.cpp puts them in the document.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "otoc/spec.hpp"
#include "otoc/validate.hpp"

namespace otoc::codec::detail {

nlohmann::json problem_spec_schema(ProblemKind);
nlohmann::json simulation_spec_schema(ModelKind);
nlohmann::json regime_game_schema();  // {"game": {...}}
nlohmann::json bound_schema(const Bound&);
// An initial guess as the result's starts show it, and its schema for any problem.
nlohmann::json guess_json(const InitialGuess&);
nlohmann::json any_guess_schema();
// The pointers a problem spec of this kind cannot do without, from its schema:
// each required field, or a required object whose every field is required.
std::vector<std::string> required_pointers(ProblemKind);

}  // namespace otoc::codec::detail
