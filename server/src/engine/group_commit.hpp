// Group commit, for both stores: writes queue up, one writer thread takes
// whatever is pending and commits it as one batch, so a burst of
// submissions shares the commits (the fsyncs, the round trips). A caller of
// write() returns once its write is durable, with the write's own error if
// it failed; write_async() returns at once and its callback runs on the
// writer thread once the write is durable (it may queue writes, never wait
// for one). The driver supplies how a batch runs (one transaction, what one
// failing write undoes, retries): RunBatch settles every write it is given.
#pragma once

#include <chrono>
#include <condition_variable>
#include <exception>
#include <functional>
#include <future>
#include <mutex>
#include <thread>
#include <vector>

#include "engine.hpp"

namespace otoc::server {

template <typename Op>
class GroupCommit {
 public:
  using Clock = std::chrono::steady_clock;
  using Done = std::function<void(std::exception_ptr)>;
  struct Pending {
    Op op;
    Clock::time_point deadline;  // a driver that retries gives up on it then
    Done done;
    bool async = false;
  };
  using Batch = std::vector<Pending>;
  using RunBatch = std::function<void(Batch&)>;

  // `coalesce`: a batch of asynchronous writes only waits this long for
  // more to join it (up to `coalesce_max`), unless a write somebody waits
  // for arrives.
  explicit GroupCommit(RunBatch run, std::chrono::milliseconds coalesce = {},
                       std::size_t coalesce_max = 256)
      : run_(std::move(run)), coalesce_(coalesce), coalesce_max_(coalesce_max) {
    writer_ = std::thread([this] { loop(); });
  }
  ~GroupCommit() { stop(); }
  GroupCommit(const GroupCommit&) = delete;
  GroupCommit& operator=(const GroupCommit&) = delete;

  // What is queued is written (or given up) first.
  void stop() {
    {
      std::lock_guard lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    if (writer_.joinable()) writer_.join();
  }

  void write(Op op, Clock::duration wait = Clock::duration::max()) {
    auto done = std::make_shared<std::promise<void>>();
    auto future = done->get_future();
    {
      std::lock_guard lock(mu_);
      if (stop_) throw StoreError("store is closed");
      pending_.push_back({std::move(op), deadline(wait), [done](std::exception_ptr e) {
                            e ? done->set_exception(e) : done->set_value();
                          }});
    }
    cv_.notify_one();
    future.get();  // rethrows the write's or the commit's error
  }

  void write_async(Op op, Done done, Clock::duration wait = Clock::duration::max()) {
    bool wake = false, closed = false;
    {
      std::lock_guard lock(mu_);
      closed = stop_;
      if (!closed) {
        // The writer needs waking for the first write of a batch only (later
        // ones join it when its coalescing wait ends) or a full batch: each
        // wake-up could take the core from the worker calling this.
        wake = pending_.empty() || pending_.size() + 1 >= coalesce_max_;
        pending_.push_back({std::move(op), deadline(wait), std::move(done), true});
      }
    }
    if (closed) return settle(done, std::make_exception_ptr(StoreError("store is closed")));
    if (wake) cv_.notify_one();
  }

  // For a driver retrying a batch: the writes queued meanwhile join it.
  void absorb(Batch& batch) {
    std::lock_guard lock(mu_);
    for (auto& p : pending_) batch.push_back(std::move(p));
    pending_.clear();
  }

  // Tells a write's caller how it ended; a callback's own failure is its
  // caller's, and the writer goes on.
  static void settle(const Done& done, std::exception_ptr error) {
    try {
      done(std::move(error));
    } catch (...) {
    }
  }

 private:
  static Clock::time_point deadline(Clock::duration wait) {
    return wait == Clock::duration::max() ? Clock::time_point::max() : Clock::now() + wait;
  }

  void loop() {
    for (;;) {
      Batch batch;
      {
        std::unique_lock lock(mu_);
        cv_.wait(lock, [&] { return stop_ || !pending_.empty(); });
        if (pending_.empty()) return;  // stopping, and drained
        auto only_async = [&] {
          for (const auto& p : pending_)
            if (!p.async) return false;
          return true;
        };
        if (!stop_ && coalesce_.count() > 0 && only_async())
          cv_.wait_for(lock, coalesce_, [&] {
            return stop_ || pending_.size() >= coalesce_max_ || !pending_.back().async;
          });
        batch.swap(pending_);
      }
      run_(batch);
    }
  }

  const RunBatch run_;
  const std::chrono::milliseconds coalesce_;
  const std::size_t coalesce_max_;
  std::mutex mu_;
  std::condition_variable cv_;
  Batch pending_;
  bool stop_ = false;
  std::thread writer_;
};

}  // namespace otoc::server
