#include "metrics.hpp"

#include <sstream>

namespace otoc::server {

namespace {
// A label value as the text format wants it: backslash, quote and newline escaped.
std::string label_value(const std::string& v) {
  std::string out;
  for (char c : v) {
    if (c == '\\' || c == '"') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out;
}
}  // namespace

void Metrics::request(int status) {
  auto cls = status >= 100 && status < 600 ? size_t(status / 100 - 1) : 5;
  http_[cls].fetch_add(1, std::memory_order_relaxed);
}

void Metrics::finished(JobStatus outcome, double solve_seconds) {
  switch (outcome) {
    case JobStatus::succeeded: succeeded_++; break;
    case JobStatus::failed: failed_++; break;
    case JobStatus::cancelled: cancelled_++; break;
    case JobStatus::queued:
    case JobStatus::running: return;  // not an outcome
  }
  size_t b = 0;
  while (b < kBuckets.size() && solve_seconds > kBuckets[b]) ++b;
  hist_[b]++;
  solve_us_sum_ += static_cast<std::uint64_t>(solve_seconds * 1e6);
}

void Metrics::point_finished(double solve_seconds) {
  points_finished_.fetch_add(1, std::memory_order_relaxed);
  point_us_sum_.fetch_add(static_cast<std::uint64_t>(solve_seconds * 1e6),
                          std::memory_order_relaxed);
}

std::string Metrics::render(const NodeInfo& node, std::size_t queue_depth, std::size_t running,
                            int workers, const std::map<JobStatus, std::size_t>& sweeps) const {
  std::ostringstream o;
  o << "# HELP otoc_node_info The node answering: its id, role, store and version.\n"
    << "# TYPE otoc_node_info gauge\n"
    << "otoc_node_info{node=\"" << label_value(node.id) << "\",role=\"" << label_value(node.role)
    << "\",store=\"" << label_value(node.store) << "\",version=\"" << label_value(OTOC_VERSION)
    << "\"} 1\n";
  o << "# HELP otoc_queue_depth Jobs waiting for a worker.\n# TYPE otoc_queue_depth gauge\n"
    << "otoc_queue_depth " << queue_depth << "\n"
    << "# HELP otoc_jobs_running Jobs being solved now.\n# TYPE otoc_jobs_running gauge\n"
    << "otoc_jobs_running " << running << "\n"
    << "# HELP otoc_workers Solver threads.\n# TYPE otoc_workers gauge\n"
    << "otoc_workers " << workers << "\n"
    << "# HELP otoc_jobs_submitted_total Jobs accepted (202).\n"
    << "# TYPE otoc_jobs_submitted_total counter\n"
    << "otoc_jobs_submitted_total " << submitted_.load() << "\n"
    << "# HELP otoc_jobs_rejected_total Jobs refused because the queue was full.\n"
    << "# TYPE otoc_jobs_rejected_total counter\n"
    << "otoc_jobs_rejected_total{reason=\"queue_full\"} " << rejected_full_.load() << "\n"
    << "# HELP otoc_jobs_finished_total Jobs that ended, by outcome.\n"
    << "# TYPE otoc_jobs_finished_total counter\n"
    << "otoc_jobs_finished_total{outcome=\"succeeded\"} " << succeeded_.load() << "\n"
    << "otoc_jobs_finished_total{outcome=\"failed\"} " << failed_.load() << "\n"
    << "otoc_jobs_finished_total{outcome=\"cancelled\"} " << cancelled_.load() << "\n"
    << "# HELP otoc_solve_seconds Wall time of finished solves.\n"
    << "# TYPE otoc_solve_seconds histogram\n";
  std::uint64_t cumulative = 0;
  for (size_t b = 0; b < hist_.size(); ++b) {
    cumulative += hist_[b].load();
    o << "otoc_solve_seconds_bucket{le=\"";
    if (b < kBuckets.size())
      o << kBuckets[b];
    else
      o << "+Inf";
    o << "\"} " << cumulative << "\n";
  }
  o << "otoc_solve_seconds_sum " << double(solve_us_sum_.load()) / 1e6 << "\n"
    << "otoc_solve_seconds_count " << cumulative << "\n"
    << "# HELP otoc_http_responses_total HTTP responses by status class.\n"
    << "# TYPE otoc_http_responses_total counter\n";
  const char* classes[] = {"1xx", "2xx", "3xx", "4xx", "5xx", "other"};
  for (size_t i = 0; i < http_.size(); ++i)
    o << "otoc_http_responses_total{code=\"" << classes[i] << "\"} " << http_[i].load() << "\n";
  // Points per second is rate(otoc_sweep_points_finished_total[1m]).
  o << "# HELP otoc_sweeps_submitted_total Sweeps accepted (202).\n"
    << "# TYPE otoc_sweeps_submitted_total counter\n"
    << "otoc_sweeps_submitted_total " << sweeps_submitted_.load() << "\n"
    << "# HELP otoc_sweep_points_finished_total Sweep points solved.\n"
    << "# TYPE otoc_sweep_points_finished_total counter\n"
    << "otoc_sweep_points_finished_total " << points_finished_.load() << "\n"
    << "# HELP otoc_sweep_point_seconds_total Wall time of solved sweep points.\n"
    << "# TYPE otoc_sweep_point_seconds_total counter\n"
    << "otoc_sweep_point_seconds_total " << double(point_us_sum_.load()) / 1e6 << "\n"
    << "# HELP otoc_sweeps Sweeps held, by status.\n# TYPE otoc_sweeps gauge\n";
  for (auto s : kJobStatuses) {
    auto it = sweeps.find(s);
    o << "otoc_sweeps{status=\"" << name(s) << "\"} " << (it == sweeps.end() ? 0 : it->second)
      << "\n";
  }
  return o.str();
}

}  // namespace otoc::server
