// Where a document comes from: the otoc version and commit that wrote it and
// a hash of the spec it was solved from. Results, simulation results, job
// summaries and sweep rows carry it, so a number can be traced to its build
// and its exact input.
#pragma once

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "otoc/spec.hpp"

namespace otoc::codec {

// This build's version ("0.2.0"; CHANGELOG.md says what each changed in the
// JSON contract) and the git commit it was built from: found by CMake at
// configure time, or the OTOC_COMMIT it was given, else "unknown".
const char* version();
const char* commit();

// The canonical text of a JSON value, RFC 8785 (JSON Canonicalization
// Scheme): object keys sorted by their UTF-16 code units, no whitespace,
// every number as ECMAScript's Number.prototype.toString writes that double
// (2.0 is "2", 1e-7 is "1e-7"), strings escaped as JSON.stringify does. Any
// JCS implementation (JSON.stringify with sorted keys, for these documents)
// gives the same bytes.
std::string canonical_text(const nlohmann::json&);
std::string sha256_hex(std::string_view);  // lower-case hex

struct Provenance {
  std::string otoc_version = version();
  std::string otoc_commit = commit();
  // sha256_hex(canonical_text(to_json(spec))): the spec as solved, with
  // every default filled in, which `otoc solve` prints under "spec" and the
  // service's /jobs/{id}/spec returns.
  std::string spec_sha256;
};

Provenance provenance(const ProblemSpec&);
Provenance provenance(const SimulationSpec&);
// {"otoc_version", "otoc_commit", "spec_sha256"}: members of the documents
// that carry them, not an object of their own.
nlohmann::json to_json(const Provenance&);
// For documents otoc wrote: throws nlohmann::json's exceptions if malformed.
Provenance parse_provenance(const nlohmann::json&);

}  // namespace otoc::codec
