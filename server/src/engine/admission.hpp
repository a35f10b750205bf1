// One admission path for jobs and sweeps: the cost against the budget (422
// naming the fields and the flag) and the server accepting (503), then the
// engine's insert, which decides the Idempotency-Key before the queue's
// bound: a request with a key seen before answers what its first request
// answered (its id, replayed) even when the queue has filled since; one
// racing the first waits for it, and goes on as the first if that one was
// refused; with another body, a 422 naming the first's id. Past the bound,
// 503 queue-full with Retry-After.
#pragma once

#include "engine.hpp"
#include "errors.hpp"
#include "idempotency.hpp"
#include "otoc/validate.hpp"

namespace otoc::server {

inline void admit_check(std::vector<FieldError> over_budget, bool accepting) {
  if (!over_budget.empty()) throw InvalidSpec(std::move(over_budget));
  if (!accepting) throw unavailable("shutting-down", "the server is shutting down", 5);
}

struct QueueBound {
  const char* unit;  // "job", "sweep point"
  std::size_t limit;
  const char* flag;
  int retry_after;  // seconds
};

// The engine's answer to inserting `r`, `asked` places of `bound`: the first
// request's record for a replay, none for a new one.
template <typename Record>
std::optional<Record> admitted(Admitted<Record> in, const Record& r, const char* kind,
                               const QueueBound& bound, std::size_t asked) {
  if (in.earlier && in.earlier->request != r.request)
    throw key_reused(r.idempotency_key, kind, in.earlier->id);
  if (in.full)
    throw unavailable("queue-full",
                      "the queue is full: " + std::to_string(asked) + " more " + bound.unit +
                          "(s) would pass the " + std::to_string(bound.limit) +
                          " that may wait to run (" + bound.flag + "); retry later",
                      bound.retry_after);
  return std::move(in.earlier);
}

}  // namespace otoc::server
