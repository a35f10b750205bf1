#include "watch.hpp"

#include <chrono>
#include <exception>
#include <optional>
#include <thread>

#include "convert.hpp"

namespace py = pybind11;

namespace otoc::python {

void Channel::report(const char* kind, nlohmann::json data) {
  {
    std::lock_guard lock(mu_);
    events_.emplace_back(kind, std::move(data));
  }
  cv_.notify_one();
}

void run_watched(Channel& ch, const py::object& callback, const std::function<void()>& work) {
  // The ident of the main thread, the only one whose signal handlers run.
  const bool main_thread =
      PyThread_get_thread_ident() ==
      py::module_::import("threading").attr("main_thread")().attr("ident").cast<unsigned long>();
  const bool has_callback = !callback.is_none();
  std::exception_ptr failure;
  std::optional<py::error_already_set> raised;
  {
    py::gil_scoped_release nogil;
    std::thread worker([&] {
      try {
        work();
      } catch (...) {
        failure = std::current_exception();
      }
      {
        std::lock_guard lock(ch.mu_);
        ch.done_ = true;
      }
      ch.cv_.notify_all();
    });
    for (bool done = false; !done;) {
      std::vector<std::pair<const char*, nlohmann::json>> batch;
      {
        std::unique_lock lock(ch.mu_);
        const auto ready = [&] { return ch.done_ || !ch.events_.empty(); };
        if (main_thread)
          ch.cv_.wait_for(lock, std::chrono::milliseconds(50), ready);
        else
          ch.cv_.wait(lock, ready);
        batch.swap(ch.events_);
        done = ch.done_;
      }
      if (raised) continue;  // cancelled: only wait for the work to stop
      if (batch.empty() && !main_thread) continue;
      py::gil_scoped_acquire gil;
      try {
        if (has_callback)
          for (auto& [kind, data] : batch) callback(kind, to_python(data));
        if (main_thread && PyErr_CheckSignals() != 0) throw py::error_already_set();
      } catch (py::error_already_set& e) {
        raised.emplace(std::move(e));
        ch.cancel_.store(true, std::memory_order_relaxed);
      }
    }
    worker.join();
  }
  if (raised) throw std::move(*raised);
  if (failure) std::rethrow_exception(failure);
}

}  // namespace otoc::python
