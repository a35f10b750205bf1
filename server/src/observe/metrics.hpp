// Counters for GET /metrics (Prometheus text format 0.0.4). Lock-free where
// it is on the request path; the gauges are read from the job service.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <map>
#include <string>

#include "job.hpp"

namespace otoc::server {

// Which node answers a scrape: otoc_node_info{node, role, store, version} 1
// (Prometheus's info pattern), so that each node's series can be told apart
// and joined on its labels when several nodes share one database.
struct NodeInfo {
  std::string id, role, store;
};

class Metrics {
 public:
  void request(int status);
  void submitted() { submitted_.fetch_add(1, std::memory_order_relaxed); }
  void rejected_full() { rejected_full_.fetch_add(1, std::memory_order_relaxed); }
  // outcome: succeeded, failed or cancelled
  void finished(JobStatus outcome, double solve_seconds);
  void sweep_submitted() { sweeps_submitted_.fetch_add(1, std::memory_order_relaxed); }
  void point_finished(double solve_seconds);

  // `sweeps`: how many sweeps the service holds in each status.
  std::string render(const NodeInfo& node, std::size_t queue_depth, std::size_t running,
                     int workers, const std::map<JobStatus, std::size_t>& sweeps = {}) const;

 private:
  static constexpr std::array<double, 11> kBuckets = {0.01, 0.05, 0.1, 0.25, 0.5, 1,
                                                      2.5,  5,    10,  30,   120};
  std::array<std::atomic<std::uint64_t>, 6> http_{};  // 1xx..5xx, other
  std::atomic<std::uint64_t> submitted_{0}, rejected_full_{0};
  std::atomic<std::uint64_t> succeeded_{0}, failed_{0}, cancelled_{0};
  std::array<std::atomic<std::uint64_t>, kBuckets.size() + 1> hist_{};  // last = +Inf
  std::atomic<std::uint64_t> solve_us_sum_{0};
  std::atomic<std::uint64_t> sweeps_submitted_{0}, points_finished_{0}, point_us_sum_{0};
};

}  // namespace otoc::server
