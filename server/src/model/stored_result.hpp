// A job's result as the store keeps it: what one forward and one backward
// pass cannot give back (the final control, the history, the stats and
// warnings), and the full result document rebuilt from it on read (core's
// replay) and written out piece by piece, never whole in memory. The text is
// exactly result_json(result, provenance).dump(): the API's bytes do not depend on
// how a result was stored.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "otoc/codec/provenance.hpp"
#include "otoc/result.hpp"
#include "otoc/spec.hpp"

namespace otoc::server {

struct StoredResult {
  std::string legacy;  // a result document stored whole (schema 3 and before); else empty
  std::string doc;     // JSON: coordinates, status, breakdown, J, theta, history, stats, warnings
  std::vector<double> u;  // the final control, one value per interval
  bool empty() const { return legacy.empty() && doc.empty(); }
};

// Needs r.has_solution().
StoredResult compact(const SolveResult& r);

// A result rebuilt from its compact form. A compact result stored by otoc
// 0.1.0 before it kept gradient_norm has none: its document says null there,
// and its convergence, when it has none stored either, is judged without it
// (judge_stored).
struct Expanded {
  SolveResult result;
  bool gradient_norm_known = true;
};
// The whole result again (replay of the stored control). Throws
// std::invalid_argument for a doc this version cannot read, InvalidSpec for
// a spec that no longer validates.
Expanded expand(const ProblemSpec&, const StoredResult&);

// The result's document: codec::to_json, with the provenance when given, and
// gradient_norm null when it is not known.
nlohmann::json result_json(const SolveResult&, const std::optional<codec::Provenance>&,
                           bool gradient_norm_known = true);

// The document's text in pieces: next() appends the next piece (at most a
// few tens of KB) to `out` and returns false once there is none.
class ResultWriter {
 public:
  // With a provenance, the document carries it (otoc_version, otoc_commit, spec_sha256).
  explicit ResultWriter(std::shared_ptr<const SolveResult>,
                        const std::optional<codec::Provenance>& provenance = std::nullopt,
                        bool gradient_norm_known = true);
  bool next(std::string& out);

 private:
  std::shared_ptr<const SolveResult> result_;
  std::vector<std::string> texts_;                 // the document around the arrays
  std::vector<const std::vector<double>*> holes_;  // the arrays, between texts_
  std::size_t piece_ = 0, offset_ = 0;  // texts_[piece_], then holes_[piece_] from offset_
  bool in_hole_ = false;
};

// The whole text at once (small results, tests).
std::string result_text(std::shared_ptr<const SolveResult>);

}  // namespace otoc::server
