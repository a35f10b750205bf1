// The member tables of the documents otoc writes, as results.cpp keeps them,
// for the sweep table and the schema document.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "otoc/result.hpp"
#include "otoc/summary.hpp"

namespace otoc::codec::detail {

nlohmann::json to_json_trajectory(const Trajectory&);
// The summary's members, in order: a sweep row's columns after its status.
const std::vector<std::string>& summary_columns();
// otoc_version, otoc_commit, spec_sha256.
const std::vector<std::string>& provenance_columns();
nlohmann::json summary_schema(bool with_provenance);
nlohmann::json provenance_schema();
// Iterate, SolveStats, Restart, InitialGuess, StartOutcome, Trajectory,
// SolveResult, FixedPoint, Regime, RegimeResult, SimulationResult,
// SolveSummary, FieldError, FieldErrors.
void add_result_schemas(nlohmann::json& defs);
// SweepAxis, SweepDocument, SweepRow, SweepTable, SweepCsv (sweep.cpp).
void add_sweep_schemas(nlohmann::json& defs);

}  // namespace otoc::codec::detail
