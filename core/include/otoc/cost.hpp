// What a solve will cost before it runs: its work (grid-interval passes),
// the threads it starts and its peak memory. Every front end admits a
// request by these figures, so they are derived here, next to the buffers
// they count, and nowhere else.
#pragma once

#include <cstddef>

#include "otoc/spec.hpp"

namespace otoc {

struct SolveCost {
  // Grid-interval passes, N x (K + 1) per start: what the solve's time grows
  // with (0.7 iterations/s at N = 10^6 on the development VM).
  double work = 0;
  // Threads the starts run on at once (1 without starts).
  unsigned threads = 1;
  // Peak heap of the solve: every running start's buffers and result, and
  // the best result a multi-start keeps meanwhile.
  double peak_bytes = 0;
  // The values (doubles) in one returned result's arrays: trajectory,
  // costates, switching function, control, continuation and history. A
  // front end that writes the result out scales this by its own format.
  double result_values = 0;
};

// The cost of a valid spec (validated_grid() would not throw). `max_threads`
// caps the threads of a multi-start as solve_threads() does; 0 = no cap.
SolveCost estimate_cost(const ProblemSpec&, unsigned max_threads = 0);

// The threads a multi-start solve runs its starts on: solver.threads, or
// one per hardware thread when 0, at most one per start, at most
// `max_threads` when that is not 0; 1 without starts.
unsigned solve_threads(const SolverOptions&, unsigned max_threads = 0);

}  // namespace otoc
