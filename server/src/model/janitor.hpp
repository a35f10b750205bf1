// A housekeeping thread shared by the job and sweep services: it runs its
// work when nudged (retention by count: something finished) and at least
// once a period (retention by age needs the clock, not an event).
#pragma once

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

namespace otoc::server {

class Janitor {
 public:
  Janitor(std::chrono::milliseconds period, std::function<void()> work)
      : period_(period), work_(std::move(work)) {}
  ~Janitor() { stop(); }
  Janitor(const Janitor&) = delete;
  Janitor& operator=(const Janitor&) = delete;

  void start() {
    std::lock_guard lock(mu_);
    if (!thread_.joinable() && !stop_) thread_ = std::thread([this] { loop(); });
  }
  // Runs the work soon; callable under the caller's own locks (the work runs
  // on the janitor's thread, with no lock of the janitor's held).
  void nudge() {
    {
      std::lock_guard lock(mu_);
      nudged_ = true;
    }
    cv_.notify_all();
  }
  // Idempotent; waits for a run in progress to end.
  void stop() {
    {
      std::lock_guard lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }

 private:
  void loop() {
    std::unique_lock lock(mu_);
    while (!stop_) {
      cv_.wait_for(lock, period_, [&] { return stop_ || nudged_; });
      if (stop_) break;
      nudged_ = false;
      lock.unlock();
      work_();
      lock.lock();
    }
  }

  const std::chrono::milliseconds period_;
  const std::function<void()> work_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false, nudged_ = false;
  std::thread thread_;
};

}  // namespace otoc::server
