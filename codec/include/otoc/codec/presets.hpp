// The paper's examples as ready-made specs (SPEC §6), served by the tool and the server.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace otoc {

struct Preset {
  std::string name;  // fig2a, ..., fig3-otoc
  std::string kind;  // "solve" or "simulate"
  std::string description;
  nlohmann::json spec;  // a problem spec (solve) or a simulation spec (simulate)
  std::optional<double> published_J, published_theta;  // paper's figure captions
  std::optional<double> paper_seconds;                 // MATLAB run time reported
  std::optional<double> independent_J;  // SPEC §6: a separate implementation of this scheme
};

const std::vector<Preset>& presets();
const Preset* find_preset(const std::string& name);

}  // namespace otoc
