// Admission by the resource model: a request's cost (the core's estimate
// for a job, the codec's sum over a sweep's points) against this server's
// budgets, before anything is queued, expanded further or run. Over a
// budget is an InvalidSpec (422) naming the fields that set the cost and
// the flag that sets the budget.
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include "otoc/codec/sweep.hpp"
#include "otoc/spec.hpp"
#include "otoc/validate.hpp"

namespace otoc::server {

struct Budget {
  double max_work = 0;            // --max-work: one job's or one point's work
  double max_request_memory = 0;  // --max-request-memory: one solve's peak bytes
  double max_keep_bytes = 0;      // --max-keep-bytes: a keep = full sweep's result bytes
  unsigned solve_threads = 0;     // a multi-start's threads: the worker's share (0 = no cap)
  // A running solve's estimated peak, held until the pointer goes: the
  // node's memory account, which heavy reads are admitted against.
  std::function<std::shared_ptr<void>(double bytes)> hold_memory = [](double) { return nullptr; };
};

// The threads each of `workers` may give one solve: the hardware threads
// shared among them, at least one.
unsigned thread_share(int workers);

std::vector<FieldError> over_budget(const ProblemSpec&, const Budget&);
// Each error at the axis value of the point that costs most (blame_point),
// or at the axes as a whole.
std::vector<FieldError> over_budget(const codec::Sweep&, const Budget&);

}  // namespace otoc::server
