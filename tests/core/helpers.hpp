// Shared fixtures of the core tests: the paper presets as parsed specs.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "otoc/codec/codec.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/solver.hpp"

namespace otoc::test {

inline ProblemSpec preset_spec(const std::string& name) {
  return codec::parse_problem(find_preset(name)->spec);
}

inline const std::vector<std::string>& solve_preset_names() {
  static const std::vector<std::string> names = {"fig2a", "fig2b", "fig4a",
                                                 "fig4b", "fig5a", "fig5b"};
  return names;
}

inline bool all_finite(const std::vector<double>& v) {
  for (double d : v)
    if (!std::isfinite(d)) return false;
  return true;
}

}  // namespace otoc::test
