// One point of a sweep, solved by the codec as `otoc sweep` solves it, so
// the service's table is the CLI's, bit for bit (sweeps.cpp). Nothing a
// point does fails the service: a solve that throws is a failed row.
#pragma once

#include <chrono>
#include <cstddef>
#include <string>

#include <nlohmann/json.hpp>

#include "otoc/codec/sweep.hpp"

namespace otoc::server {

struct SolvedPoint {
  nlohmann::ordered_json row;
  std::string result;  // keep = full and a solution: the whole result
  bool ok = false;
};

// A point still running at `timeout` (0 = none) stops, failed with a
// "timeout: ..." error and its best control's summary.
SolvedPoint solve_point_safely(const codec::Sweep&, std::size_t index,
                               std::chrono::milliseconds timeout);

}  // namespace otoc::server
