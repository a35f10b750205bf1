// The pointers of every error parse_sweep reports: what the sweep tests assert on.
#pragma once

#include <string>
#include <vector>

#include "otoc/codec/sweep.hpp"

inline std::vector<std::string> sweep_errors(const nlohmann::json& doc) {
  try {
    otoc::codec::parse_sweep(doc);
  } catch (const otoc::InvalidSpec& e) {
    std::vector<std::string> out;
    for (const auto& f : e.errors()) out.push_back(f.pointer);
    return out;
  }
  return {};
}
