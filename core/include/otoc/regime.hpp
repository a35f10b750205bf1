// Regime classification of the feedback-evolving game (SPEC §4, paper Fig. 1).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "otoc/spec.hpp"

namespace otoc {

struct Eigenvalue {
  double re = 0, im = 0;
};

struct FixedPoint {
  double x = 0, n = 0;
  Eigenvalue eigenvalues[2];
  std::string kind;  // "stable node", "saddle", "unstable focus", ...
};

struct Regime {
  std::string label;    // TOC1..TOC4, V1, V2, OTOC, boundary
  std::string outcome;  // in words
  double a0 = 0, b0 = 0, G0 = 0, G1 = 0, delta = 0;
  std::optional<double> rho;             // OTOC: cycle attracts iff rho > 1
  std::vector<FixedPoint> fixed_points;  // corners, edges, interior (u = 0)
};

Regime classify(const Game&);

}  // namespace otoc
