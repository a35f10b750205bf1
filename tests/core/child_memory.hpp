// A function run in a forked child, and the peak memory it took: how the
// memory tests measure an allocation without holding it in the test process.
#pragma once

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <functional>

#include <doctest/doctest.h>

namespace otoc::test {

inline double resident_bytes() {
  std::ifstream in("/proc/self/statm");
  long pages = 0, resident = 0;
  in >> pages >> resident;
  return static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE));
}

// The peak of `fn`'s own memory: the child's peak resident set less what it
// started with. `fn` returns the child's exit code; -1 when it died of a signal.
struct ChildRun {
  int exit_code = -1;
  double peak_bytes = 0;
};
inline ChildRun in_child(const std::function<int()>& fn) {
  std::fflush(nullptr);
  const double before = resident_bytes();
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    int code = 5;  // an exception out of `fn`
    try {
      code = fn();
    } catch (...) {
    }
    _exit(code);
  }
  int status = 0;
  rusage usage{};
  REQUIRE(wait4(pid, &status, 0, &usage) == pid);
  ChildRun run;
  if (WIFEXITED(status)) run.exit_code = WEXITSTATUS(status);
  run.peak_bytes = static_cast<double>(usage.ru_maxrss) * 1024 - before;
  return run;
}

}  // namespace otoc::test
