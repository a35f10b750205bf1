// Regime labels (SPEC §4) against the shared table of cases, which the
// dashboard's classifier test reads too, and fixed points checked against the
// vector field.
#include <doctest/doctest.h>

#include <fstream>
#include <set>

#include "helpers.hpp"
#include "problems.hpp"

using namespace otoc;
using nlohmann::json;

namespace {
Regime regime(Payoffs A0, double theta = 0.5) {
  Game g;
  g.A0 = A0;
  g.theta = theta;
  return classify(g);
}
}  // namespace

TEST_CASE("the paper's three examples get their labels") {
  CHECK(regime({5, 2, 3, 3}).label == "TOC1");
  CHECK(regime({4.5, 4, 3, 3}).label == "V2");
  const Regime otoc = regime({7, 4, 3, 3});
  CHECK(otoc.label == "OTOC");
  REQUIRE(otoc.rho);
  CHECK(*otoc.rho == doctest::Approx(4.0 / 3.0));
}

TEST_CASE("every case of the shared regime table gets its label") {
  // tests/data/regime_cases.json: {"cases": [{"A0", "A1", "theta", "label"}]}.
  const json table = json::parse(std::ifstream(OTOC_REGIME_CASES_JSON));
  const json& cases = table.at("cases");
  std::set<std::string> labels;
  for (const json& c : cases) {
    const json game = {{"A0", c.at("A0")}, {"A1", c.at("A1")}, {"theta", c.at("theta")}};
    CAPTURE(game.dump());
    CHECK(classify(codec::parse_regime({{"game", game}})).label ==
          c.at("label").get<std::string>());
    labels.insert(c.at("label").get<std::string>());
  }
  // Every region of Figure 1 and its boundary is in the table.
  CHECK(labels ==
        std::set<std::string>{"TOC1", "TOC2", "TOC3", "TOC4", "V1", "V2", "OTOC", "boundary"});
}

TEST_CASE("fixed points are zeros of the vector field, interior one where SPEC puts it") {
  for (Payoffs A0 :
       {Payoffs{5, 2, 3, 3}, Payoffs{4.5, 4, 3, 3}, Payoffs{7, 4, 3, 3}, Payoffs{2, 6, 3, 3}}) {
    Game g;
    g.A0 = A0;
    const Regime r = classify(g);
    ProblemSpec s = default_spec(ProblemKind::incentive);
    s.game = g;
    const detail::IncentiveProblem p(s);
    bool interior = false;
    for (const auto& fp : r.fixed_points) {
      CHECK(p.f(detail::IncentiveProblem::State{fp.x, fp.n}, 0.0).norm() < 1e-12);
      if (fp.x > 0 && fp.x < 1 && fp.n > 0 && fp.n < 1) {
        interior = true;
        CHECK(fp.x == doctest::Approx(1 / 1.5));
        CHECK(fp.n == doctest::Approx(r.G0 / (r.G0 - r.G1)));
      }
    }
    CHECK(interior == (r.G0 > 0));
  }
}

TEST_CASE("stability of the interior point follows the sign of Delta") {
  auto interior = [](const Regime& r) {
    for (const auto& fp : r.fixed_points)
      if (fp.n > 0 && fp.n < 1 && fp.x > 0 && fp.x < 1) return fp;
    FAIL("no interior fixed point");
    return FixedPoint{};
  };
  const auto v2 = interior(regime({4.5, 4, 3, 3}));
  CHECK(v2.eigenvalues[0].re < 0);
  CHECK(v2.kind.find("stable") == 0);
  const auto otoc = interior(regime({7, 4, 3, 3}));
  CHECK(otoc.eigenvalues[0].re > 0);
  CHECK(regime({5, 2, 3, 3}).fixed_points.size() >= 5);
  // TOC1: the interior point is unstable (Delta > 0 for every coordination game
  // with a defection-dominant A1), not a stable equilibrium.
  const auto toc1 = interior(regime({5, 2, 3, 3}));
  CHECK(toc1.eigenvalues[0].re > 0);
  CHECK(toc1.kind.find("unstable") == 0);
}
