#include "engine.hpp"

namespace otoc::server {

std::string out_of_attempts(int max_attempts) {
  return "stopped renewing its lease on each of its " + std::to_string(max_attempts) +
         " attempt(s) (--max-attempts)";
}

std::uint64_t Engine::work_epoch() const {
  std::lock_guard lock(work_mu_);
  return work_epoch_;
}

void Engine::wait_work(std::uint64_t seen, std::chrono::milliseconds timeout) {
  std::unique_lock lock(work_mu_);
  work_cv_.wait_for(lock, timeout, [&] { return work_epoch_ != seen; });
}

void Engine::wake() {
  {
    std::lock_guard lock(work_mu_);
    ++work_epoch_;
  }
  work_cv_.notify_all();
}

}  // namespace otoc::server
