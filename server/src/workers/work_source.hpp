// Where the workers' tasks come from: the job service and the sweep
// service each claim their own work from the engine and hand it over as a
// task; the worker pool (worker_pool.hpp) runs it.
#pragma once

#include <chrono>
#include <functional>

#include "run_solve.hpp"

namespace otoc::server {

// The pool's side of a running task's stop hook, asked after the task's
// own (a cancel, a lost lease): shutdown's grace is over (preempt), then
// the deadline (timeout, `timeout` after the task started; 0 = none).
struct Stop {
  std::function<StopRequest()> asked;
  std::chrono::milliseconds timeout{0};  // for the error a timed-out task names it in
};
using Task = std::function<void(const Stop&)>;

class WorkSource {
 public:
  virtual ~WorkSource() = default;
  // One task, claimed (its work is this node's until it ends); empty when
  // there is none. `express`: only work within the express lane's bound.
  virtual Task take(bool express) = 0;
  // Shutdown begins: no new submissions, event streams end.
  virtual void stopping() {}
  // The workers have stopped: what is still held goes back to the queue.
  virtual void drained() {}
};

}  // namespace otoc::server
