// Reads that compute or build much per request: a job's result recomputed
// from its compact form, a keep = "summary" sweep point's result solved
// again, a sweep's table, a list with every spec. Each holds a slot while
// it runs (and while its answer streams out); at most `max_reads` at once,
// within `max_bytes` of estimated memory together with what the node's
// running solves hold (hold(): one account). Beyond either, 503 with
// Retry-After, so that readers cannot take the server's memory or its cores
// from health checks and polls. One read on an idle node always gets its
// slot: it is within the one-request budget its job or sweep was admitted
// under.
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
          (reads_ == 0 && solves_ == 0) ||
          (reads_ < max_reads_ && (max_bytes_ <= 0 || held_ + bytes_ + bytes <= max_bytes_));
      if (room) {
        ++reads_;
        bytes_ += bytes;
        return std::shared_ptr<void>(this,
                                     [this, bytes](void*) { give_back(bytes, reads_, bytes_); });
      }
    }
    throw unavailable("too-many-reads",
                      "too many large reads at once (" + what + "): at most " +
                          std::to_string(max_reads_) + " (--max-heavy-reads) within " +
                          std::to_string(static_cast<long long>(max_bytes_ / 1e6)) +
                          " MB (--max-request-memory) with what running solves hold; retry "
                          "shortly",
                      1);
  }

  // A running solve's estimated peak bytes until the pointer goes: never
  // refused (the solve was admitted), it leaves reads less room.
  std::shared_ptr<void> hold(double bytes) {
    std::lock_guard lock(mu_);
    ++solves_;
    held_ += bytes;
    return std::shared_ptr<void>(this, [this, bytes](void*) { give_back(bytes, solves_, held_); });
  }

  int running() const {
    std::lock_guard lock(mu_);
    return reads_;
  }

 private:
  void give_back(double bytes, int& count, double& total) {
    std::lock_guard lock(mu_);
    --count;
    total -= bytes;
  }
  const int max_reads_;
  const double max_bytes_;
  mutable std::mutex mu_;
  int reads_ = 0, solves_ = 0;
  double bytes_ = 0, held_ = 0;  // reads', solves'
};

}  // namespace otoc::server
