#include "worker_pool.hpp"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

namespace otoc::server {

namespace {

// Solves are background work: on a small machine the HTTP threads should win
// the CPU when both want it, so polls stay fast while a solve runs.
void lower_thread_priority() {
  auto tid = static_cast<id_t>(::syscall(SYS_gettid));
  ::setpriority(PRIO_PROCESS, tid, 10);
}

// A worker that found no work asks again after this even without a signal
// (one missed while a database connection was down).
constexpr auto kIdlePoll = std::chrono::milliseconds(1500);

}  // namespace

WorkerPool::WorkerPool(Engine& engine, std::vector<WorkSource*> sources, PoolOptions options)
    : engine_(engine), sources_(std::move(sources)), options_(options) {}

void WorkerPool::start() {
  for (int i = 0; i < options_.workers; ++i) threads_.emplace_back([this] { loop(false); });
  if (options_.express && options_.workers > 0) threads_.emplace_back([this] { loop(true); });
}

void WorkerPool::loop(bool express) {
  lower_thread_priority();
  for (;;) {
    const auto epoch = engine_.work_epoch();
    {
      std::lock_guard lock(mu_);
      if (stopping_) return;  // what is still queued stays queued
      ++busy_;
    }
    Task task;
    for (auto* source : sources_) {
      if ((task = source->take(express)) || express) break;  // express: the first source only
    }
    if (task)  // the deadline from now: a task is one job's run, or one sweep point
      task({with_deadline([this] { return preempt_ ? StopRequest::preempt : StopRequest::none; },
                          options_.timeout),
            options_.timeout});
    {
      std::lock_guard lock(mu_);
      --busy_;
    }
    cv_idle_.notify_all();
    if (!task) engine_.wait_work(epoch, kIdlePoll);
  }
}

void WorkerPool::shutdown(std::chrono::milliseconds grace) {
  {
    std::lock_guard lock(mu_);
    if (stopped_) return;
    stopped_ = true;
  }
  for (auto* source : sources_) source->stopping();
  {
    std::unique_lock lock(mu_);
    stopping_ = true;
    engine_.wake();  // idle workers return
    if (busy_ > 0) {
      spdlog::info("shutdown: waiting up to {:.1f} s for {} running job(s) and sweep point(s)",
                   double(grace.count()) / 1000, busy_);
      if (!cv_idle_.wait_for(lock, grace, [&] { return busy_ == 0; })) {
        spdlog::warn(
            "shutdown: grace period over; interrupting {} job(s) and sweep point(s), "
            "they stay queued",
            busy_);
        preempt_ = true;
      }
    }
  }
  for (auto& t : threads_) t.join();  // a preempted solve stops within one iteration
  threads_.clear();
  for (auto* source : sources_) source->drained();
}

}  // namespace otoc::server
