// One pool of solver threads for the whole node, fed by its work sources
// in order (jobs first, then sweep points, so a sweep never starves
// interactive use): a worker takes a task from the first source that has
// one, runs it, and waits for the engine's work signal when none has.
// The pool owns what every task shares: the threads (at nice 10, so polls
// stay fast), the express lane (one more thread that takes only short jobs
// from the first source), the deadline of a task, and preemption at
// shutdown once the grace period is over.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

#include "engine.hpp"
#include "work_source.hpp"

namespace otoc::server {

struct PoolOptions {
  int workers = 1;
  bool express = false;                  // one more thread for short jobs only
  std::chrono::milliseconds timeout{0};  // a task's deadline (--job-timeout); 0 = none
};

class WorkerPool {
 public:
  WorkerPool(Engine&, std::vector<WorkSource*> sources, PoolOptions);
  ~WorkerPool() { shutdown(std::chrono::milliseconds(0)); }
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  void start();
  // SIGTERM: the sources stop taking submissions, the workers take no more
  // tasks, running ones get `grace` to end and are then preempted (their
  // work stays queued); once the workers stopped the sources give back what
  // they hold. Idempotent.
  void shutdown(std::chrono::milliseconds grace);

 private:
  void loop(bool express);

  Engine& engine_;
  const std::vector<WorkSource*> sources_;
  const PoolOptions options_;
  std::mutex mu_;
  std::condition_variable cv_idle_;  // a task ended
  std::size_t busy_ = 0;
  bool stopping_ = false, stopped_ = false;
  std::atomic<bool> preempt_{false};
  std::vector<std::thread> threads_;
};

}  // namespace otoc::server
