// The JSON contract of SPEC §5, shared by the command-line tool and the server.
// Parsing is strict: unknown fields, wrong types and out-of-range values throw
// InvalidSpec, naming every bad field by JSON pointer.
#pragma once

#include <nlohmann/json.hpp>

#include "otoc/regime.hpp"
#include "otoc/result.hpp"
#include "otoc/spec.hpp"
#include "otoc/validate.hpp"

namespace otoc::codec {

using nlohmann::json;

ProblemSpec parse_problem(const json&);
SimulationSpec parse_simulation(const json&);
// A regime request: {"game": {...}}; a problem or simulation spec is accepted too.
Game parse_regime(const json&);

json to_json(const ProblemSpec&);  // the spec with every default filled in
json to_json(const SimulationSpec&);
json to_json(const SolveResult&);
json to_json(const SimulationResult&);
json to_json(const Regime&);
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
json to_json(const Restart&);  // {"coordinates", "reason"}
// {"guess", "J", "theta", "gradient_norm", "status", "iterations"}: one start
// of a multi-start solve (J, theta, gradient_norm null if it has no solution).
json to_json(const StartOutcome&);
json to_json(const std::vector<FieldError>&);

// Every default a front end needs to show a blank form, from the core's
// default_spec: {"problems": {"incentive": spec, ...}, "simulations": {"game":
// spec, "opinion": spec}, "required": [pointers with no default]}.
json defaults();  // [{"pointer", "message"}, ...]

}  // namespace otoc::codec
