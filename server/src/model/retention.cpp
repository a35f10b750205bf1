#include "retention.hpp"

namespace otoc::server {

std::vector<std::string> jobs_to_prune(const std::vector<FinishedJob>& newest_first,
                                       const RetentionPolicy& policy, std::int64_t now_ms) {
  std::vector<std::string> doomed;
  if (!policy.enabled()) return doomed;
  const auto cutoff = now_ms - static_cast<std::int64_t>(policy.max_age_s * 1000);
  long kept = 0;
  for (const auto& job : newest_first) {
    const bool too_many = policy.max_count > 0 && kept >= policy.max_count;
    const bool too_old = policy.max_age_s > 0 && job.finished_ms < cutoff;
    if (too_many || too_old)
      doomed.emplace_back(job.id);
    else
      ++kept;
  }
  return doomed;
}

}  // namespace otoc::server
