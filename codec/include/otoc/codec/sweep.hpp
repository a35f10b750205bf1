// Parameter sweeps: a base spec and axes of values at JSON pointers into it,
// expanded into numbered point specs. The CLI and the service both expand a
// sweep here, so point i is the same spec everywhere.
#pragma once

#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "otoc/codec/codec.hpp"
#include "otoc/cost.hpp"
#include "otoc/solver.hpp"
#include "otoc/summary.hpp"

namespace otoc::codec {

inline constexpr std::size_t kMaxSweepPoints = 100'000;
// A sweep's axes, and the values they hold in all (zip: each axis has one per
// point): bounds checked on the document's counts before any axis is expanded.
inline constexpr std::size_t kMaxSweepAxes = 64;
inline constexpr std::size_t kMaxSweepValues = 1'000'000;

enum class AxisSpacing { values, linear, log };
inline constexpr AxisSpacing kAxisSpacings[] = {AxisSpacing::values, AxisSpacing::linear,
                                                AxisSpacing::log};
// The document's key for a spacing: "values", "linspace" or "logspace".
const char* name(AxisSpacing);
enum class SweepMode { grid, zip };  // grid: cartesian product, first axis slowest
inline constexpr SweepMode kSweepModes[] = {SweepMode::grid, SweepMode::zip};
const char* name(SweepMode);
enum class SweepKeep { summary, full };
inline constexpr SweepKeep kSweepKeeps[] = {SweepKeep::summary, SweepKeep::full};
const char* name(SweepKeep);
// Where a point's solve starts. cold: the base's solver.initial_guess, every
// point on its own. continuation: the points of each chain (below) in index
// order, each from its predecessor's solved control (the first from the
// base's start), so a map follows a branch of optima. both: each point
// solved cold and continued, the row keeping the larger J (start_won says
// which, start_gap by how much); the chain follows the continued solves.
enum class WarmStart { cold, continuation, both };
inline constexpr WarmStart kWarmStarts[] = {WarmStart::cold, WarmStart::continuation,
                                            WarmStart::both};
const char* name(WarmStart);

struct SweepAxis {
  std::string path;  // a JSON pointer into the spec: "/objective/C2", "/game/A0/0"
  AxisSpacing spacing = AxisSpacing::values;
  std::vector<json> values;  // every value of the axis, expanded
};

// What running a sweep costs, from every point's SolveCost (otoc/cost.hpp),
// found while parse_sweep validates the points.
struct SweepCost {
  double work = 0;        // every point's work
  double point_work = 0;  // the point with the most: `longest`
  std::size_t longest = 0;
  double point_bytes = 0;  // the largest peak of one point's solve and result: `heaviest`
  std::size_t heaviest = 0;
  // keep = full: the bytes of every point's result document (an upper
  // bound: each number at its longest); 0 for keep = summary.
  double keep_bytes = 0;
  double point_keep_bytes = 0;  // the largest one point's, at `heaviest_kept`
  std::size_t heaviest_kept = 0;
  // warm_start continuation or both: the bytes of every point's stored
  // start (a control, kResultBytesPerValue a value), kept with its row so
  // that its result can be solved again; 0 for cold.
  double start_bytes = 0;
};

// The bytes of a result document with `values` numbers, written out: at most
// kResultBytesPerValue each ("-1.2345678901234567e-300," is 25).
inline constexpr double kResultBytesPerValue = 25;
// The bytes the codec holds to write one out: its JSON tree and its text.
inline constexpr double kResultTreeBytesPerValue = 16;

// One point's peak memory: its solve's, and with keep = full its result
// as a JSON tree and as text besides. Its kept bytes: that text (0 for summary).
double point_peak_bytes(SweepKeep, const SolveCost&);
double point_kept_bytes(SweepKeep, const SolveCost&);

struct Sweep {
  json base;  // the base spec with every default filled in
  std::vector<SweepAxis> axes;
  SweepMode mode = SweepMode::grid;
  SweepKeep keep = SweepKeep::summary;
  WarmStart warm_start = WarmStart::cold;
  SweepCost cost;  // set by parse_sweep

  // A chain: the points continuation solves one after another, the unit of
  // parallel work and of sharding. grid: a run of the last (fastest) axis's
  // values, the others fixed; zip: the whole sweep; cold: each point alone.
  // Chain c holds the indices [c * chain_length(), (c + 1) * chain_length()).
  std::size_t chain_length() const;
  std::size_t chains() const;

  std::size_t points() const;
  // The index into each axis's values of point `index`.
  std::vector<std::size_t> coordinates(std::size_t index) const;
  json point_spec(std::size_t index) const;  // the base with point `index`'s values set
};

// Parses a sweep document ({"base", "axes", "mode", "keep"}; base is a spec or
// {"preset", "overrides"}) and validates every point's spec; throws
// InvalidSpec naming the axis value that makes a point invalid
// ("/axes/1/values/3", with the spec field's own message). The number of
// points and of values is checked on the document's counts before an axis
// is expanded. `max_threads` caps a multi-start point's threads in the
// cost, as the caller of solve_point caps them (0 = no cap).
Sweep parse_sweep(const json&, unsigned max_threads = 0);
json to_json(const Sweep&);  // the canonical document, axes as values
// Sweep::chain_length() of a canonical document (to_json's), read off it
// without expanding or validating a point: what a store chunks a sweep by.
std::size_t chain_length(const json& document);

// {"preset": NAME, "overrides": {...}} as the preset's spec with the overrides
// merged in (RFC 7386); any other document is returned as it is. `kind` is
// "solve" or "simulate"; errors name /preset or /overrides. parse_problem and
// parse_simulation take the preset form themselves, and name an error of the
// merged spec by the override that made it: prefer them.
json expand_preset(const json& body, const std::string& kind);

// A point's outcome: a summary, or the error that kept it from one.
struct PointOutcome {
  std::optional<SolveSummary> summary;
  std::string error;  // set when there is no summary
};

// Point `index` solved: its row and, with keep = full and a solution, its whole
// result. The CLI and the service both solve points here, so their tables
// agree bit for bit. Throws only what parse_problem and solve() throw.
struct SolvedPoint {
  nlohmann::ordered_json row;
  std::optional<json> result;
  // continuation and both: the start of the point's continued solve (none at
  // a chain's head: the base's), which a caller stores to solve the point
  // again (point_problem), and the start its chain's next point takes (none
  // when the point broke down: the next starts from the base's).
  std::optional<InitialGuess> start, next;
  bool succeeded() const { return row["status"] == "succeeded"; }
};
// `hooks` lets a caller bound the point (the server's --job-timeout); a
// point stopped and discarded (SolveHooks::discard_stopped) has no row;
// `max_threads` caps a multi-start's threads (solve_threads(); 0 = no cap).
// `timed_out`, asked of a solve that stopped: true when the caller's clock
// stopped it, which its row and result then both say (mark_time_limit).
// `start`: a continued point's start, its predecessor's SolvedPoint::next
// (ignored for cold sweeps; none: the base's).
SolvedPoint solve_point(const Sweep&, std::size_t index, const SolveHooks& hooks = {},
                        unsigned max_threads = 0, const std::function<bool()>& timed_out = {},
                        const std::optional<InitialGuess>& start = {});

// The start a continued point takes from its predecessor's solution: the
// solved control, clipped into `next`'s control set (an axis on u_max moves
// it). The CLI and the service both continue a chain with it.
InitialGuess next_start(const ProblemSpec& next, const SolveResult& solved);

// The spec whose solve is point `index`'s result: the point's spec, solved
// from `start` (its stored SolvedPoint::start) unless the cold start is the
// one kept (`cold_won`, a "both" row's start_won). Solving it gives the
// point's result again, bit for bit.
ProblemSpec point_problem(const Sweep&, std::size_t index, const std::optional<InitialGuess>& start,
                          bool cold_won = false);
// A start as JSON (solver.initial_guess's form) and back, for storing it.
json to_json(const InitialGuess&);
InitialGuess start_from_json(const json&);

// Where a field error of point `index`'s spec is reported: the value of the
// axis whose field it names ("/axes/1/values/3"), or the axes as a whole with
// the point's values in the message. parse_sweep reports invalid points so.
FieldError blame_point(const Sweep&, std::size_t index, const FieldError&);

// The table of a sweep: "index", each axis path, "status" (succeeded or
// failed), then the summary's fields, with solver.sensitivities in the base a
// "dJ:" + pointer per parameter (parameter_pointer()), "error", and the point's provenance
// (otoc_version, otoc_commit, spec_sha256). One row per point. With warm_start
// continuation or both, before "error": forward_passes, backward_passes,
// gradient_passes (the point's solves', both of them for "both"), and for
// both start_won ("cold" or "continuation") and start_gap (the kept J minus
// the other, >= 0; null where one of them broke down).
std::vector<std::string> point_columns(const Sweep&);
nlohmann::ordered_json point_row(const Sweep&, std::size_t index, const PointOutcome&);
// A job's summary; with a provenance, as the service shows it.
json to_json(const SolveSummary&);
json to_json(const SolveSummary&, const Provenance&);
// The table as columns, {"columns": {column: [each row's value, in order]}}
// (a column a row lacks is null): the JSON form of the CSV below.
nlohmann::ordered_json point_table(const std::vector<std::string>& columns,
                                   const std::vector<nlohmann::ordered_json>& rows);
// CSV (RFC 4180): a header of `columns`, then each row's cells in that order
// (a column the row lacks is an empty cell). Each line ends in CRLF.
std::string csv_header(const std::vector<std::string>& columns);
std::string csv_row(const nlohmann::ordered_json& row, const std::vector<std::string>& columns);
std::string csv_line(const std::vector<std::string>& cells);  // cells already escaped
std::string csv_cell(const nlohmann::ordered_json& value);

}  // namespace otoc::codec
