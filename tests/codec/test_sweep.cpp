// Sweep documents: point order and values for grid and zip and every axis
// kind, every validation error with its pointer, and the table's rows.
#include <doctest/doctest.h>

#include <cmath>

#include "helpers.hpp"
#include "otoc/codec/sweep.hpp"
#include "sweep_errors.hpp"

using namespace otoc;
using nlohmann::json;

namespace {

json fig4a_sweep(json axes, const char* mode = "grid") {
  return {{"base", {{"preset", "fig4a"}, {"overrides", {{"solver", {{"iterations", 2}}}}}}},
          {"axes", std::move(axes)},
          {"mode", mode}};
}

std::string first_message(const json& doc) {
  try {
    codec::parse_sweep(doc);
  } catch (const InvalidSpec& e) {
    return e.errors().front().message;
  }
  return "";
}

}  // namespace

TEST_CASE("sweep: grid points vary the first axis slowest, zip takes axes together") {
  const json axes = {{{"path", "/objective/C2"}, {"values", {0.5, 1, 2}}},
                     {{"path", "/game/theta"}, {"linspace", {0.3, 0.9, 4}}}};
  const codec::Sweep grid = codec::parse_sweep(fig4a_sweep(axes));
  REQUIRE(grid.points() == 12);
  CHECK(grid.coordinates(0) == std::vector<std::size_t>{0, 0});
  CHECK(grid.coordinates(1) == std::vector<std::size_t>{0, 1});
  CHECK(grid.coordinates(4) == std::vector<std::size_t>{1, 0});
  CHECK(grid.coordinates(11) == std::vector<std::size_t>{2, 3});
  const json p5 = grid.point_spec(5);
  CHECK(p5["objective"]["C2"] == 1);
  CHECK(p5["game"]["theta"] == 0.5);
  // Everything but the axes is the base with its defaults filled in.
  json base = p5;
  base["objective"]["C2"] = grid.base["objective"]["C2"];
  base["game"]["theta"] = grid.base["game"]["theta"];
  CHECK(base == grid.base);
  CHECK(grid.base["solver"]["iterations"] == 2);
  CHECK(grid.base["solver"]["max_backtracks"] == 50);  // a default, filled in

  const json zip_axes = {{{"path", "/objective/C2"}, {"values", {0.5, 1, 2}}},
                         {{"path", "/game/A0/0"}, {"values", {4.5, 5, 6}}}};
  const codec::Sweep zip = codec::parse_sweep(fig4a_sweep(zip_axes, "zip"));
  REQUIRE(zip.points() == 3);
  CHECK(zip.point_spec(2)["objective"]["C2"] == 2);
  CHECK(zip.point_spec(2)["game"]["A0"] == json({6, 4, 3, 3}));
}

TEST_CASE("sweep: linspace and logspace hit both ends exactly and print as typed") {
  const json axes = {{{"path", "/objective/C2"}, {"logspace", {0.001, 1, 13}}},
                     {{"path", "/game/theta"}, {"linspace", {0.3, 0.9, 7}}}};
  const codec::Sweep s = codec::parse_sweep(fig4a_sweep(axes));
  const auto& C2 = s.axes[0].values;
  const auto& theta = s.axes[1].values;
  REQUIRE(C2.size() == 13);
  CHECK(C2.front() == 0.001);
  CHECK(C2[4] == 0.01);
  CHECK(C2[8] == 0.1);
  CHECK(C2.back() == 1.0);
  for (std::size_t i = 1; i < C2.size(); ++i)
    CHECK(C2[i].get<double>() / C2[i - 1].get<double>() ==
          doctest::Approx(std::pow(10.0, 0.25)).epsilon(1e-13));
  CHECK(theta == json({0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9}));
  const codec::Sweep one =
      codec::parse_sweep(fig4a_sweep({{{"path", "/game/theta"}, {"linspace", {0.6, 0.6, 1}}}}));
  CHECK(one.points() == 1);
  CHECK(one.point_spec(0)["game"]["theta"] == 0.6);
  // Axes round-trip through the canonical document.
  CHECK(codec::to_json(codec::parse_sweep(codec::to_json(s))) == codec::to_json(s));
}

TEST_CASE("sweep: initial guesses and whole objects are axis values too") {
  const json guesses = {{{"type", "zero"}}, {{"type", "constant"}, {"value", 0.5}}};
  const codec::Sweep s =
      codec::parse_sweep(fig4a_sweep({{{"path", "/solver/initial_guess"}, {"values", guesses}}}));
  CHECK(codec::parse_problem(s.point_spec(1)).solver.initial_guess.kind == GuessKind::constant);
}

TEST_CASE("sweep: every validation error names its place") {
  using V = std::vector<std::string>;
  const json theta = {{"path", "/game/theta"}, {"values", {0.5}}};
  CHECK(sweep_errors(json::array()) == V{""});
  CHECK(sweep_errors({{"axes", {theta}}}) == V{"/base"});
  CHECK(sweep_errors({{"base", {{"preset", "nope"}}}, {"axes", {theta}}}) == V{"/base/preset"});
  CHECK(sweep_errors({{"base", {{"problem", "incentive"}}}, {"axes", {theta}}}) ==
        V{"/base/game", "/base/initial"});
  CHECK(sweep_errors(fig4a_sweep(json::array())) == V{"/axes"});
  CHECK(sweep_errors(fig4a_sweep({theta}, "spiral")) == V{"/mode"});
  json extra = fig4a_sweep({theta});
  extra["points"] = 3;
  CHECK(sweep_errors(extra) == V{"/points"});
  extra = fig4a_sweep({theta});
  extra["keep"] = "some";
  CHECK(sweep_errors(extra) == V{"/keep"});

  CHECK(sweep_errors(fig4a_sweep({{{"path", "/game/zeta"}, {"values", {1}}}})) ==
        V{"/axes/0/path"});
  CHECK(sweep_errors(fig4a_sweep({{{"path", "game/theta"}, {"values", {1}}}})) ==
        V{"/axes/0/path"});
  CHECK(sweep_errors(fig4a_sweep({{{"path", "/game/A0/4"}, {"values", {1}}}})) ==
        V{"/axes/0/path"});
  CHECK(sweep_errors(fig4a_sweep({{{"path", "/control/u_max"}, {"values", {1}}}})) ==
        V{"/axes/0/path"});  // propaganda has no control bounds
  CHECK(sweep_errors(fig4a_sweep({theta, theta})) == V{"/axes/1/path"});
  CHECK(sweep_errors(fig4a_sweep({{{"path", "/game/A0"}, {"values", {json({1, 2, 3, 4})}}},
                                  {{"path", "/game/A0/0"}, {"values", {1}}}})) ==
        V{"/axes/1/path"});
  CHECK(sweep_errors(fig4a_sweep({{{"path", "/game/theta"}}})) == V{"/axes/0"});
  CHECK(sweep_errors(
            fig4a_sweep({{{"path", "/game/theta"}, {"values", {1}}, {"linspace", {0, 1, 2}}}})) ==
        V{"/axes/0"});
  CHECK(sweep_errors(fig4a_sweep({{{"path", "/game/theta"}, {"values", json::array()}}})) ==
        V{"/axes/0/values"});
  CHECK(sweep_errors(fig4a_sweep({{{"path", "/game/theta"}, {"linspace", {0, 1}}}})) ==
        V{"/axes/0/linspace"});
  CHECK(sweep_errors(fig4a_sweep({{{"path", "/game/theta"}, {"linspace", {0.1, 1, 0}}}})) ==
        V{"/axes/0/linspace/2"});
  CHECK(sweep_errors(fig4a_sweep({{{"path", "/game/theta"}, {"logspace", {0, 1, 3}}}})) ==
        V{"/axes/0/logspace"});
  CHECK(sweep_errors(fig4a_sweep({{{"path", "/game/theta"}, {"linspace", {0.1, 1, 2.5}}}})) ==
        V{"/axes/0/linspace"});

  // A value that makes a point invalid: the axis value, with the field's message.
  const json bad = fig4a_sweep({{{"path", "/objective/C2"}, {"values", {1, 2}}},
                                {{"path", "/game/theta"}, {"values", {0.5, 0.7, -1, 0.9}}}});
  CHECK(sweep_errors(bad) == V{"/axes/1/values/2"});
  CHECK(first_message(bad).rfind("/game/theta: must be", 0) == 0);
  const json bad_range = fig4a_sweep({{{"path", "/game/theta"}, {"linspace", {-0.5, 0.5, 3}}}});
  CHECK(sweep_errors(bad_range) == V{"/axes/0/linspace", "/axes/0/linspace"});  // -0.5 and 0
  CHECK(first_message(bad_range).find("(value 0, -0.5)") != std::string::npos);
  CHECK(sweep_errors(fig4a_sweep({{{"path", "/solver/iterations"}, {"values", {2, "many"}}}})) ==
        V{"/axes/0/values/1"});
  // Two axes that are each valid but not together: blamed on the pair.
  const json pair = fig4a_sweep({{{"path", "/horizon"}, {"values", {50, 50.005}}},
                                 {{"path", "/solver/dt"}, {"values", {0.01, 0.1}}}},
                                "zip");
  CHECK(sweep_errors(pair).size() == 1);

  // Sizes: zip lengths must agree; a grid may hold at most 100,000 points.
  CHECK(sweep_errors(fig4a_sweep({{{"path", "/objective/C2"}, {"values", {1, 2}}}, theta},
                                 "zip")) == V{"/axes/1"});
  CHECK(sweep_errors(fig4a_sweep({{{"path", "/objective/C2"}, {"linspace", {1, 2, 1000}}},
                                  {{"path", "/game/theta"}, {"linspace", {0.1, 1, 101}}}})) ==
        V{"/axes"});
}

TEST_CASE("sweep: a point's row holds the axis values, the summary and no NaN") {
  const codec::Sweep s =
      codec::parse_sweep({{"base", {{"preset", "fig2a"}}},
                          {"axes", {{{"path", "/game/theta"}, {"values", {0.5, 0.7}}}}}});
  const ProblemSpec spec = codec::parse_problem(s.point_spec(1));
  const SolveResult r = solve(spec);
  REQUIRE(spec.game.theta == 0.7);
  codec::PointOutcome outcome;
  outcome.summary = summarise(spec, r);
  const auto row = codec::point_row(s, 1, outcome);
  std::vector<std::string> keys;
  for (const auto& [k, v] : row.items()) keys.push_back(k);
  CHECK(keys == codec::point_columns(s));
  CHECK(row["/game/theta"] == 0.7);
  CHECK(row["status"] == "succeeded");
  CHECK(row["J"] == r.J);  // bit for bit
  CHECK(row["regime"] == "V2");
  CHECK(row["o_T"].is_null());
  CHECK(row["x_T"] == r.trajectory.x.back());
  // Point 1 is fig2a itself, which from u_0 = 0 ends in the local optimum
  // with 16 switches (SPEC §7).
  CHECK(row["switches"] == 16);
  CHECK(row["J"] == solve(test::preset_spec("fig2a")).J);
  CHECK(row["max_abs_u"] == 1.0);
  const auto failed = codec::point_row(s, 0, {std::nullopt, "numerical breakdown: x"});
  CHECK(failed["status"] == "failed");
  CHECK(failed["J"].is_null());
  CHECK(failed["error"] == "numerical breakdown: x");
  CHECK(codec::csv_cell(nlohmann::ordered_json("a,\"b\"")) == "\"a,\"\"b\"\"\"");
  CHECK(codec::csv_cell(nlohmann::ordered_json(nullptr)).empty());
}

TEST_CASE(
    "sweep: a point's row carries its solve's warnings, J's rounding near a corner among them") {
  // fig5b under lbfgsb: x comes within 4e-12 of 1, where the plain-coordinate
  // J is rounding (tests/core/test_rounding.cpp); clean fig4a has none.
  const codec::Sweep s = codec::parse_sweep(
      {{"base", {{"preset", "fig5b"}, {"overrides", {{"solver", {{"method", "lbfgsb"}}}}}}},
       {"axes", {{{"path", "/objective/C2"}, {"values", {0.001}}}}}});
  const codec::SolvedPoint p = codec::solve_point(s, 0, {});
  const SolveResult r = solve(codec::parse_problem(s.point_spec(0)));
  REQUIRE_FALSE(r.warnings.empty());
  CHECK(p.row["warnings"] == nlohmann::ordered_json(r.warnings));
  CHECK(p.row["warnings"].dump().find("extended precision") != std::string::npos);
  const codec::Sweep clean = codec::parse_sweep(
      {{"base", {{"preset", "fig4a"}}}, {"axes", {{{"path", "/objective/C2"}, {"values", {1}}}}}});
  CHECK(codec::solve_point(clean, 0, {}).row["warnings"] == nlohmann::ordered_json::array());
  // A failed point has no solve, so no warnings.
  CHECK(codec::point_row(clean, 0, {std::nullopt, "numerical breakdown: x"})["warnings"].is_null());
}
