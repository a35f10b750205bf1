// Regime classification (SPEC §4): which of the paper's Figure 1 regions a
// game falls in, and the fixed points of the uncontrolled (x, n) dynamics.
#include "otoc/regime.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "otoc/validate.hpp"
#include "problems.hpp"

namespace otoc {
namespace {

FixedPoint fixed_point(const detail::IncentiveProblem& p, double x, double n) {
  const Eigen::Matrix2d J = p.dfdy({x, n}, 0.0);
  const double tr = J.trace(), det = J(0, 0) * J(1, 1) - J(0, 1) * J(1, 0);
  const double disc = tr * tr / 4 - det;
  FixedPoint fp{x, n, {}, {}};
  if (disc >= 0) {
    const double s = std::sqrt(disc);
    fp.eigenvalues[0] = {tr / 2 + s, 0};
    fp.eigenvalues[1] = {tr / 2 - s, 0};
    const double hi = fp.eigenvalues[0].re, lo = fp.eigenvalues[1].re;
    if (hi < 0)
      fp.kind = "stable node";
    else if (lo > 0)
      fp.kind = "unstable node";
    else if (lo < 0 && hi > 0)
      fp.kind = "saddle";
    else
      fp.kind = "non-hyperbolic";
  } else {
    const double s = std::sqrt(-disc);
    fp.eigenvalues[0] = {tr / 2, s};
    fp.eigenvalues[1] = {tr / 2, -s};
    fp.kind = tr < 0 ? "stable focus" : (tr > 0 ? "unstable focus" : "center");
  }
  return fp;
}

std::string boundary_reason(double a0, double b0, double delta) {
  if (a0 == 0 && b0 == 0) return "a0 = R0-T0 = 0 and b0 = S0-P0 = 0: the game at n = 0 is neutral";
  if (a0 == 0) return "a0 = R0-T0 = 0: the game at n = 0 sits between two game types";
  if (b0 == 0) return "b0 = S0-P0 = 0: the game at n = 0 sits between two game types";
  (void)delta;
  return "Delta = 0: the interior fixed point is a center of the linearisation, on the border of "
         "V2 and OTOC";
}

bool finite(const FixedPoint& fp) {
  return std::isfinite(fp.x) && std::isfinite(fp.n) && std::isfinite(fp.eigenvalues[0].re) &&
         std::isfinite(fp.eigenvalues[0].im) && std::isfinite(fp.eigenvalues[1].re) &&
         std::isfinite(fp.eigenvalues[1].im);
}

Regime classify_unchecked(const Game& game);

// A derived value that overflows (payoffs near the largest double, an
// epsilon so small that 1/epsilon does) would reach a client as null or
// "nan": refuse it instead, naming the inputs it is derived from.
void require_finite(const Game& game, const Regime& r) {
  std::vector<FieldError> errors;
  auto refuse = [&](std::initializer_list<const char*> inputs, const std::string& what) {
    for (const char* input : inputs)
      errors.push_back({std::string("/game/") + input,
                        what + " is not a finite number for this game; use smaller magnitudes"});
  };
  const detail::GameTerms t(game);
  if (!std::isfinite(t.a0) || !std::isfinite(t.b0)) refuse({"A0"}, "a0 = R0 - T0 or b0 = S0 - P0");
  if (!std::isfinite(t.a1) || !std::isfinite(t.b1)) refuse({"A1"}, "a1 = R1 - T1 or b1 = S1 - P1");
  if (errors.empty()) {
    if (!std::isfinite(r.G0) || !std::isfinite(r.G1))
      refuse({"theta"}, "G0 = a0 + theta b0 or G1 = a1 + theta b1");
    else if (!std::isfinite(r.delta) || (r.rho && !std::isfinite(*r.rho)))
      refuse({"A0", "A1"}, "Delta or rho, products of the A0 and A1 payoff differences,");
  }
  if (errors.empty()) {
    for (const FixedPoint& fp : r.fixed_points) {
      if (finite(fp)) continue;
      // The eigenvalues scale with 1/epsilon: if the same game at epsilon = 1
      // is finite, epsilon is what overflows.
      Game unit = game;
      unit.epsilon = 1;
      bool epsilon_did = std::isfinite(1 / game.epsilon);
      if (epsilon_did) {
        const Regime at_unit = classify_unchecked(unit);
        epsilon_did = std::all_of(at_unit.fixed_points.begin(), at_unit.fixed_points.end(),
                                  [](const FixedPoint& p) { return finite(p); });
      } else {
        epsilon_did = true;
      }
      if (epsilon_did)
        refuse({"epsilon"}, "an eigenvalue of the fixed point (" + std::to_string(fp.x) + ", " +
                                std::to_string(fp.n) + "), which scales with 1/epsilon,");
      else
        refuse({"A0", "A1"}, "a fixed point or its eigenvalues");
      break;
    }
  }
  if (!errors.empty()) throw InvalidSpec(std::move(errors));
}

}  // namespace

Regime classify(const Game& game) {
  Regime r = classify_unchecked(game);
  require_finite(game, r);
  return r;
}

namespace {

Regime classify_unchecked(const Game& game) {
  const detail::GameTerms t(game);
  const double theta = game.theta;
  Regime r;
  r.a0 = t.a0;
  r.b0 = t.b0;
  r.G0 = t.a0 + theta * t.b0;
  r.G1 = t.a1 + theta * t.b1;
  r.delta = t.a0 * (game.A1.P - game.A1.S) - t.b0 * (game.A1.T - game.A1.R);

  // The uncontrolled (x, n) field is the incentive problem's at u = 0.
  ProblemSpec s = default_spec(ProblemKind::incentive);
  s.game = game;
  const detail::IncentiveProblem p(s);
  for (double x : {0.0, 1.0})
    for (double n : {0.0, 1.0}) r.fixed_points.push_back(fixed_point(p, x, n));
  // Mixed equilibria of the game on the edges n = 0 and n = 1, where g(x, n) = 0.
  if (t.b0 != t.a0) {
    const double x = t.b0 / (t.b0 - t.a0);
    if (x > 0 && x < 1) r.fixed_points.push_back(fixed_point(p, x, 0.0));
  }
  if (t.b1 != t.a1) {
    const double x = t.b1 / (t.b1 - t.a1);
    if (x > 0 && x < 1) r.fixed_points.push_back(fixed_point(p, x, 1.0));
  }
  // Interior: ndot = 0 needs x* = 1/(1+theta); then g(x*, n) = 0 is linear in n.
  if (r.G0 != r.G1) {
    const double n = r.G0 / (r.G0 - r.G1);
    if (n > 0 && n < 1) r.fixed_points.push_back(fixed_point(p, 1 / (1 + theta), n));
  }

  const double a0 = t.a0, b0 = t.b0;
  if (a0 == 0 || b0 == 0 || (a0 > 0 && b0 > 0 && r.delta == 0)) {
    r.label = "boundary";
    r.outcome = boundary_reason(a0, b0, r.delta);
  } else if (a0 > 0 && b0 < 0) {
    r.label = r.G0 > 0 ? "TOC1" : "TOC2";
    r.outcome = r.G0 > 0 ? "tragedy of the commons: a coordination game at n = 0 with an unstable "
                           "interior fixed point; the environment is depleted"
                         : "tragedy of the commons: the environment is depleted";
  } else if (a0 < 0 && b0 < 0) {
    r.label = "TOC3";
    r.outcome = "tragedy of the commons: defection dominates and the environment is depleted";
  } else if (a0 < 0) {
    r.label = r.G0 > 0 ? "V1" : "TOC4";
    r.outcome = r.G0 > 0
                    ? "tragedy averted: the interior fixed point is stable"
                    : "tragedy of the commons with mixed strategies: the environment is depleted";
  } else if (r.delta < 0) {
    r.label = "V2";
    r.outcome = "tragedy averted: the interior fixed point is stable";
  } else {
    r.label = "OTOC";
    r.rho = (a0 * (game.A1.P - game.A1.S)) / (b0 * (game.A1.T - game.A1.R));
    std::ostringstream text;
    text << "oscillating tragedy of the commons: the heteroclinic cycle attracts (rho = " << *r.rho
         << ")";
    r.outcome = text.str();
  }
  return r;
}

}  // namespace

}  // namespace otoc
