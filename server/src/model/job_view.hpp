// The status body of a job (GET /jobs/{id}, the SSE status and done events,
// listings), as a pure function of what the service knows about the job.
#pragma once

#include <optional>

#include <nlohmann/json.hpp>

#include "job.hpp"
#include "otoc/result.hpp"

namespace otoc::server {

// {"iterations": K, "restarts": n, "iterate": null | iterate}. While a job
// runs: its solve's latest iterate, and the restarts so far (a restart sets
// the iterate back to null until the new attempt's first one). Once it has
// finished: its summary's last iterate and the restarts of its last solve.
struct Progress {
  int iterations = 0;  // K requested
  int restarts = 0;
  std::optional<IterationRecord> iterate;
};
nlohmann::json to_json(const Progress&);

// The progress a job shows: `live` until it has finished, then what its
// record says (the same before and after a server restart).
Progress shown_progress(const JobRecord&, const Progress& live);

nlohmann::json status_json(const JobRecord&, const Progress& live, bool cancel_requested);

}  // namespace otoc::server
