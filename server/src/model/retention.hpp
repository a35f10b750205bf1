// Which finished jobs retention drops, as a pure function: the service
// gathers its finished jobs under its lock, asks, and removes the answer.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace otoc::server {

struct RetentionPolicy {
  long max_count = 0;    // finished jobs kept, newest first; 0 = keep all
  double max_age_s = 0;  // seconds a finished job is kept; 0 = keep forever
  bool enabled() const { return max_count > 0 || max_age_s > 0; }
};

struct FinishedJob {
  std::string_view id;
  std::int64_t finished_ms = 0;
};

// `newest_first`: the finished jobs, newest (by id, i.e. creation) first.
// Returns the ids to drop: beyond the newest max_count, or finished more
// than max_age_s before now_ms.
std::vector<std::string> jobs_to_prune(const std::vector<FinishedJob>& newest_first,
                                       const RetentionPolicy&, std::int64_t now_ms);

}  // namespace otoc::server
