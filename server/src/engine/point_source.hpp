// Work the job service's workers take when no job is queued: a sweep's
// points. The workers prefer the jobs queue and take points one at a time,
// so a job submitted while a sweep runs starts as soon as any worker
// finishes the point it is solving: a sweep never starves interactive use.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

namespace otoc::server {

class PointSource {
 public:
  virtual ~PointSource() = default;
  // Whether a point is waiting; cheap, and called under the job service's
  // lock (so a source never calls into the job service under its own lock).
  virtual bool has_point() = 0;
  // Takes one point and solves it to its end, durably; false if there was
  // none. Once `preempt` is set (shutdown's grace is over) the point stops
  // and is left to be solved again, as a preempted job is.
  virtual bool run_point(const std::atomic<bool>& preempt) = 0;
  // Many nodes (cluster.hpp): a NOTIFY heard from any node on the work
  // channel (points may be queued) or the cancel channel (payload: an id).
  virtual void notified(const std::string& channel, const std::string& payload) {
    (void)channel;
    (void)payload;
  }
  // Many nodes: the lease tokens of the work this source holds on this node,
  // which the node's heartbeat renews (and no other lease of it). Called
  // from the heartbeat's thread, outside the job service's lock.
  virtual std::vector<std::int64_t> lease_tokens() { return {}; }
  // Many nodes: of the tokens a heartbeat renewed (`sent`), those this node
  // still holds; a point of a lease not held stops, as a job's run does.
  virtual void leases_renewed(const std::vector<std::int64_t>& sent,
                              const std::vector<std::int64_t>& held) {
    (void)sent;
    (void)held;
  }
};

}  // namespace otoc::server
