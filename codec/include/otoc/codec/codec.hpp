// The JSON contract of SPEC §5, shared by the command-line tool, the server
// and Python. Parsing is strict: unknown fields, wrong types and out-of-range
// values throw InvalidSpec, naming every bad field by JSON pointer. The
// documents' JSON Schemas (otoc/codec/schema.hpp) come from the same tables.
#pragma once

#include <nlohmann/json.hpp>

#include "otoc/codec/provenance.hpp"
#include "otoc/regime.hpp"
#include "otoc/result.hpp"
#include "otoc/spec.hpp"
#include "otoc/validate.hpp"

namespace otoc::codec {

using nlohmann::json;

// A spec, or {"preset": NAME, "overrides": {...}}: the preset's spec (of a
// solve preset for a problem, a simulate preset for a simulation) with the
// overrides merged in (RFC 7386). An error of the merged spec names the
// member of the request that made it: "/overrides/game/theta", or
// "/overrides" for a preset's field the overrides made invalid.
ProblemSpec parse_problem(const json&);
SimulationSpec parse_simulation(const json&);
// A regime request: {"game": {...}}; a problem or simulation spec, or a
// preset of either kind, is accepted too.
Game parse_regime(const json&);

json to_json(const ProblemSpec&);  // the spec with every default filled in
json to_json(const SimulationSpec&);
// A result with its provenance, as every front end writes it; without one
// (the members of the result alone) for a writer that adds it itself.
json to_json(const SolveResult&, const Provenance&);
json to_json(const SolveResult&);
json to_json(const SimulationResult&, const Provenance&);
json to_json(const SimulationResult&);
json to_json(const Regime&);
// A regime request's answer: to_json(classify(game)) with the game's warnings.
json regime_result(const Game&);
// {"k", "J", "theta", "step", "backtracks"}: one iterate, in the result's
// history, in the service's `iteration` events and in a job's progress.
json to_json(const IterationRecord&);
// {"forward_passes", "backward_passes", "gradient_passes", "solve_ms"}
json to_json(const SolveStats&);
// The inverses of the two above, for documents otoc wrote itself (a stored
// result, an event relayed between nodes): a malformed one throws
// std::invalid_argument or nlohmann::json's exceptions.
IterationRecord parse_iteration(const json&);
SolveStats parse_stats(const json&);
// A floor's outcome, as a result's `constraints` member, and its inverse
// (for a stored result: the multipliers cannot be recomputed from u).
json to_json(const ConstraintReport&);
ConstraintReport parse_constraints(const json&);
json to_json(const Restart&);  // {"coordinates", "reason"}
// {"t", "x", "n", "o"?}: states on a grid, as a result's `after` and the
// service's `states` events (u_0's, before the result) carry them.
json to_json(const Trajectory&);
// {"guess", "J", "theta", "gradient_norm", "status", "iterations"}: one start
// of a multi-start solve (J, theta, gradient_norm null if it has no solution).
json to_json(const StartOutcome&);
json to_json(const std::vector<FieldError>&);

// The JSON pointer of a model parameter in a problem spec ("/game/theta",
// "/game/A0/2", "/initial/x", "/control/u_max", ...): the key of a result's
// sensitivities, and a sweep axis's name for the same parameter.
const char* parameter_pointer(Parameter);

// Every default a front end needs to show a blank form, from the core's
// default_spec: {"problems": {"incentive": spec, ...}, "simulations": {"game":
// spec, "opinion": spec}, "required": [pointers with no default]}.
json defaults();  // [{"pointer", "message"}, ...]

}  // namespace otoc::codec
