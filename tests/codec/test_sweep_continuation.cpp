// Warm starts in sweeps: a continued point is the core's solve of its spec
// from its predecessor's solved control (checked against solve() run here),
// a chain's head and every cold point are the cold solve bit for bit, "both"
// keeps the larger J of the two, and the document's rules name their field.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

#include "helpers.hpp"
#include "otoc/codec/sweep.hpp"
#include "sweep_errors.hpp"

using namespace otoc;
using nlohmann::json;

namespace {

// fig4a on a short horizon, solved by lbfgsb: chains of three thetas.
json fig4a_chains(const char* warm_start) {
  json doc = {{"base",
               {{"preset", "fig4a"},
                {"overrides",
                 {{"horizon", 5},
                  {"after_horizon", 0},
                  {"solver", {{"method", "lbfgsb"}, {"iterations", 500}, {"dt", 0.05}}}}}}},
              {"axes",
               {{{"path", "/objective/C2"}, {"values", {0.5, 1}}},
                {{"path", "/game/theta"}, {"linspace", {0.4, 0.6, 3}}}}}};
  if (warm_start) doc["warm_start"] = warm_start;
  return doc;
}

// Every point of a sweep solved as the CLI solves a chain.
std::vector<codec::SolvedPoint> solve_all(const codec::Sweep& s) {
  std::vector<codec::SolvedPoint> out;
  std::optional<InitialGuess> start;
  for (std::size_t i = 0; i < s.points(); ++i) {
    if (i % s.chain_length() == 0) start.reset();
    out.push_back(codec::solve_point(s, i, {}, 0, {}, start));
    start = out.back().next;
  }
  return out;
}

ProblemSpec from(ProblemSpec spec, const std::vector<double>& u) {
  spec.solver.initial_guess = {};
  spec.solver.initial_guess.kind = GuessKind::values;
  spec.solver.initial_guess.values = u;
  return spec;
}

}  // namespace

TEST_CASE("continuation: chains run along the last axis; zip is one chain, cold none") {
  const codec::Sweep c = codec::parse_sweep(fig4a_chains("continuation"));
  CHECK(c.chain_length() == 3);
  CHECK(c.chains() == 2);
  CHECK(codec::parse_sweep(fig4a_chains(nullptr)).chain_length() == 1);
  CHECK(codec::parse_sweep(fig4a_chains("cold")).chains() == 6);
  json zip = fig4a_chains("both");
  zip["mode"] = "zip";
  zip["axes"][1] = {{"path", "/game/theta"}, {"values", {0.4, 0.5}}};
  const codec::Sweep z = codec::parse_sweep(zip);
  CHECK(z.chain_length() == 2);
  CHECK(z.chains() == 1);
  // The canonical document names a warm start, and a cold one as before.
  CHECK(codec::to_json(c)["warm_start"] == "continuation");
  CHECK(codec::parse_sweep(codec::to_json(c)).warm_start == codec::WarmStart::continuation);
  CHECK_FALSE(codec::to_json(codec::parse_sweep(fig4a_chains("cold"))).contains("warm_start"));
  // A store reads the chains off the canonical document, as the sweep has them.
  CHECK(codec::chain_length(codec::to_json(c)) == 3);
  CHECK(codec::chain_length(codec::to_json(z)) == 2);
  CHECK(codec::chain_length(codec::to_json(codec::parse_sweep(fig4a_chains(nullptr)))) == 1);
}

TEST_CASE("continuation: each point starts from its predecessor's solved control") {
  const codec::Sweep s = codec::parse_sweep(fig4a_chains("continuation"));
  const auto points = solve_all(s);
  // The truth, from the core: point 0 cold, 1 from 0's u, 2 from 1's, 3 cold.
  const SolveResult r0 = solve(codec::parse_problem(s.point_spec(0)));
  const SolveResult r1 = solve(from(codec::parse_problem(s.point_spec(1)), r0.u));
  const SolveResult r2 = solve(from(codec::parse_problem(s.point_spec(2)), r1.u));
  const SolveResult r3 = solve(codec::parse_problem(s.point_spec(3)));
  CHECK(points[0].row["J"] == r0.J);
  CHECK(points[1].row["J"] == r1.J);
  CHECK(points[2].row["J"] == r2.J);
  CHECK(points[3].row["J"] == r3.J);
  CHECK(points[1].row["forward_passes"] == r1.stats.forward_passes);
  CHECK(points[1].row["backward_passes"] == r1.stats.backward_passes);
  CHECK(points[2].row["gradient_passes"] == r2.stats.gradient_passes);
  // A warm start moves the numbers: the continued J is not the cold one.
  CHECK(points[1].row["J"] != solve(codec::parse_problem(s.point_spec(1))).J);
  // Heads have no stored start; a chain's last point hands on none.
  CHECK_FALSE(points[0].start);
  CHECK_FALSE(points[3].start);
  CHECK_FALSE(points[2].next);
  REQUIRE(points[1].start);
  CHECK(points[1].start->values == r0.u);
  // Stored as JSON and read back, a start solves the point again to its row.
  const InitialGuess back =
      codec::start_from_json(json::parse(codec::to_json(*points[2].start).dump()));
  CHECK(back.values == r1.u);
  CHECK(solve(codec::point_problem(s, 2, back)).J == points[2].row["J"]);
  // The row's provenance names the spec solved, start included.
  CHECK(points[2].row["spec_sha256"] ==
        codec::provenance(codec::point_problem(s, 2, back)).spec_sha256);
  // Columns: the passes before error, every row as its columns say.
  const auto cols = codec::point_columns(s);
  for (const auto& p : points) {
    std::vector<std::string> keys;
    for (const auto& [k, v] : p.row.items()) keys.push_back(k);
    CHECK(keys == cols);
  }
  const auto at = [&](const char* c) {
    return std::find(cols.begin(), cols.end(), c) - cols.begin();
  };
  CHECK(at("gradient_passes") + 1 == at("error"));
  const auto failed = codec::point_row(s, 4, {std::nullopt, "lost: x"});
  CHECK(failed["forward_passes"].is_null());
}

TEST_CASE("continuation: a cold sweep's rows are today's, bit for bit") {
  const codec::Sweep d = codec::parse_sweep(fig4a_chains(nullptr));
  const codec::Sweep c = codec::parse_sweep(fig4a_chains("cold"));
  CHECK(codec::point_columns(d) == codec::point_columns(c));
  for (const char* col : {"forward_passes", "start_won"}) {
    const auto cols = codec::point_columns(c);
    CHECK(std::find(cols.begin(), cols.end(), col) == cols.end());
  }
  // A start handed to a cold point is ignored.
  const auto p =
      codec::solve_point(c, 1, {}, 0, {},
                         from(codec::parse_problem(c.point_spec(1)), std::vector<double>(100, 0.5))
                             .solver.initial_guess);
  auto same = codec::solve_point(d, 1).row, row = p.row;
  same.erase("solve_ms"), row.erase("solve_ms");  // wall time
  CHECK(row == same);
  CHECK(p.row["J"] == solve(codec::parse_problem(d.point_spec(1))).J);
  CHECK_FALSE(p.start);
  CHECK_FALSE(p.next);
}

TEST_CASE("continuation: a start is clipped into the next point's control set") {
  // fig2a's incentive is bang-bang at u_max = 1; the next point's budget is 0.3.
  const codec::Sweep s = codec::parse_sweep(
      {{"base",
        {{"preset", "fig2a"},
         {"overrides", {{"horizon", 10}, {"after_horizon", 0}, {"solver", {{"iterations", 3}}}}}}},
       {"axes", {{{"path", "/control/u_max"}, {"values", {1, 0.3}}}}},
       {"warm_start", "continuation"}});
  const auto points = solve_all(s);
  REQUIRE(points[0].next);
  const SolveResult r0 = solve(codec::parse_problem(s.point_spec(0)));
  REQUIRE(*std::max_element(r0.u.begin(), r0.u.end()) > 0.3);
  for (std::size_t i = 0; i < r0.u.size(); ++i)
    CHECK(points[0].next->values[i] == std::clamp(r0.u[i], -0.3, 0.3));
  CHECK(points[1].row["status"] == "succeeded");
  CHECK(points[1].row["max_abs_u"].get<double>() <= 0.3);
}

TEST_CASE("continuation: under a floor a point goes on with its predecessor's multipliers") {
  const codec::Sweep s = codec::parse_sweep(
      {{"base",
        {{"preset", "fig4a"},
         {"overrides",
          {{"horizon", 10},
           {"after_horizon", 0},
           {"constraints", {{"n_min", 0.1}}},
           {"solver", {{"method", "lbfgsb"}, {"iterations", 200}, {"dt", 0.05}}}}}}},
       {"axes", {{{"path", "/constraints/n_min"}, {"values", {0.2, 0.21}}}}},
       {"warm_start", "continuation"}});
  const auto points = solve_all(s);
  const SolveResult r0 = solve(codec::parse_problem(s.point_spec(0)));
  REQUIRE(r0.constraints);
  REQUIRE(points[0].next);
  CHECK(points[0].next->multipliers == r0.constraints->multipliers);
  CHECK(points[0].next->penalty == r0.constraints->penalty);
  // The second point is the core's solve from that whole start.
  ProblemSpec warm = from(codec::parse_problem(s.point_spec(1)), points[0].next->values);
  warm.solver.initial_guess.multipliers = r0.constraints->multipliers;
  warm.solver.initial_guess.penalty = r0.constraints->penalty;
  CHECK(points[1].row["J"].get<double>() == solve(warm).J);
  // And a stored start reads back whole.
  const InitialGuess back = codec::start_from_json(codec::to_json(*points[0].next));
  CHECK(back.multipliers == points[0].next->multipliers);
  CHECK(back.penalty == points[0].next->penalty);
}

TEST_CASE("continuation: both keeps the larger J and says which and by how much") {
  const codec::Sweep b = codec::parse_sweep(fig4a_chains("both"));
  const auto both = solve_all(b);
  const auto warm = solve_all(codec::parse_sweep(fig4a_chains("continuation")));
  for (std::size_t i = 0; i < b.points(); ++i) {
    const SolveResult cold = solve(codec::parse_problem(b.point_spec(i)));
    const double w = warm[i].row["J"].get<double>();
    CAPTURE(i);
    if (i % 3 == 0) {  // a head: one start, the base's
      CHECK(both[i].row["start_won"] == "cold");
      CHECK(both[i].row["start_gap"] == 0.0);
      CHECK(both[i].row["forward_passes"] == cold.stats.forward_passes);
      continue;
    }
    CHECK(both[i].row["J"] == std::max(cold.J, w));
    CHECK(both[i].row["start_won"] == (w > cold.J ? "continuation" : "cold"));
    CHECK(both[i].row["start_gap"] == std::abs(w - cold.J));
    CHECK(both[i].row["forward_passes"] ==
          cold.stats.forward_passes + warm[i].row["forward_passes"].get<long>());
    // The chain follows the continued solves, whichever start won.
    CHECK(both[i].start->values == warm[i].start->values);
    const bool cold_won = both[i].row["start_won"] == "cold";
    CHECK(solve(codec::point_problem(b, i, both[i].start, cold_won)).J == both[i].row["J"]);
  }
}

TEST_CASE("continuation: what a warm start cannot take is named at its field") {
  using V = std::vector<std::string>;
  json bad = fig4a_chains("warm");
  CHECK(sweep_errors(bad) == V{"/warm_start"});
  json guess = fig4a_chains("continuation");
  guess["axes"][1] = {{"path", "/solver/initial_guess"},
                      {"values", {{{"type", "zero"}}, {{"type", "constant"}, {"value", 0.5}}}}};
  CHECK(sweep_errors(guess) == V{"/axes/1/path"});
  json multi = fig4a_chains("both");
  multi["base"]["overrides"]["solver"]["starts"] = json::array({{{"type", "zero"}}});
  multi["base"]["overrides"]["solver"]["initial_guess"] = nullptr;  // merge patch: removed
  CAPTURE(sweep_errors(multi));
  CHECK(sweep_errors(multi) == V{"/warm_start"});
  // Another grid per point: a predecessor's control does not fit.
  json grid = fig4a_chains("continuation");
  grid["axes"][1] = {{"path", "/solver/dt"}, {"values", {0.05, 0.1}}};
  CHECK(sweep_errors(grid) == V{"/axes/1/values/1"});
  grid["warm_start"] = "cold";
  CHECK(sweep_errors(grid).empty());
}

TEST_CASE("continuation: the stored starts count in the sweep's kept bytes") {
  const codec::Sweep c = codec::parse_sweep(fig4a_chains("continuation"));
  CHECK(c.cost.start_bytes == 6 * 100 * codec::kResultBytesPerValue);  // 5 / 0.05 = 100 values
  CHECK(codec::parse_sweep(fig4a_chains(nullptr)).cost.start_bytes == 0);
}
