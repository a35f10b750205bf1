// Reads that compute or build much per request: a job's result recomputed
// from its compact form, a keep = "summary" sweep point's result solved
// again, a sweep's table, a list with every spec. Each holds a slot while
// it runs (and while its answer streams out); at most `max_reads` at once,
// and at most `max_bytes` of their estimated memory together. Beyond
// either, 503 with Retry-After, so that many readers at once cannot take
// the server's memory or its cores from health checks and polls. One read
// alone always gets its slot: it is within the one-request budget the
// job or the sweep was admitted under.
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "errors.hpp"

namespace otoc::server {

class HeavyReads {
 public:
  HeavyReads(int max_reads, double max_bytes) : max_reads_(max_reads), max_bytes_(max_bytes) {}

  // A slot for a read of about `bytes`, released when the last copy of
  // the pointer goes; throws HttpError 503 naming `what` when refused.
  std::shared_ptr<void> take(double bytes, const std::string& what) {
    {
      std::lock_guard lock(mu_);
      const bool room =
          reads_ == 0 || (reads_ < max_reads_ && (max_bytes_ <= 0 || bytes_ + bytes <= max_bytes_));
      if (room) {
        ++reads_;
        bytes_ += bytes;
        return std::shared_ptr<void>(this, [this, bytes](void*) { give_back(bytes); });
      }
    }
    throw unavailable("too-many-reads",
                      "too many large reads at once (" + what + "): at most " +
                          std::to_string(max_reads_) + " (--max-heavy-reads) within " +
                          std::to_string(static_cast<long long>(max_bytes_ / 1e6)) +
                          " MB (--max-request-memory); retry shortly",
                      1);
  }

  int running() const {
    std::lock_guard lock(mu_);
    return reads_;
  }

 private:
  void give_back(double bytes) {
    std::lock_guard lock(mu_);
    --reads_;
    bytes_ -= bytes;
  }
  const int max_reads_;
  const double max_bytes_;
  mutable std::mutex mu_;
  int reads_ = 0;
  double bytes_ = 0;
};

}  // namespace otoc::server
