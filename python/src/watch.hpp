// Work that runs without the GIL on a thread of its own while the calling
// Python thread waits, delivers what the work reports and watches for Ctrl-C.
#pragma once

#include <pybind11/pybind11.h>

#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

namespace otoc::python {

// What the work tells the caller as it goes, and how the caller stops it.
class Channel {
 public:
  // From the work's threads: an event for the Python callback (a kind such
  // as "iteration" and the codec's JSON of it).
  void report(const char* kind, nlohmann::json data);
  // Polled by the work (SolveHooks::cancel_requested): true after Ctrl-C, or
  // after the callback raised, in the calling thread.
  bool cancelled() const { return cancel_.load(std::memory_order_relaxed); }

 private:
  friend void run_watched(Channel&, const pybind11::object&, const std::function<void()>&);
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<std::pair<const char*, nlohmann::json>> events_;
  bool done_ = false;
  std::atomic<bool> cancel_{false};
};

// Runs `work` on a new thread and waits in the calling thread with the GIL
// released, so other Python threads run meanwhile and several solves run at
// once. The calling thread takes the GIL back to call `callback(kind, data)`
// for each reported event, in order, and, on the main thread, every 50 ms to
// run the signal handlers (PyErr_CheckSignals): Python delivers SIGINT to
// the main thread's handlers only, and a wait in C++ never runs them. When a
// handler or the callback raises, the work is cancelled through the channel,
// waited for, and the Python exception propagates (KeyboardInterrupt for
// Ctrl-C); an exception of the work is rethrown in the calling thread. A
// solve stops within one line-search batch of the cancel (SolveHooks).
void run_watched(Channel&, const pybind11::object& callback, const std::function<void()>& work);

}  // namespace otoc::python
