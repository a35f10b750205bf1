#include "job_view.hpp"

#include "ids.hpp"
#include "otoc/codec/codec.hpp"

namespace otoc::server {

using nlohmann::json;

namespace {
json nullable_time(std::int64_t ms) { return ms ? json(iso8601(ms)) : json(nullptr); }
}  // namespace

json to_json(const Progress& p) {
  return {{"iterations", p.iterations},
          {"restarts", p.restarts},
          {"iterate", p.iterate ? codec::to_json(*p.iterate) : json(nullptr)}};
}

Progress shown_progress(const JobRecord& r, const Progress& live) {
  if (!is_finished(r.status)) return live;
  Progress p;
  p.iterations = r.summary ? r.summary->iterations : live.iterations;
  p.restarts = r.restarts;
  if (r.summary) p.iterate = r.summary->last_iterate();
  return p;
}

json status_json(const JobRecord& r, const Progress& live, bool cancel_requested) {
  json out = {{"id", r.id},
              {"status", name(r.status)},
              {"problem", name(r.problem)},
              {"created_at", iso8601(r.created_ms)},
              {"started_at", nullable_time(r.started_ms)},
              {"finished_at", nullable_time(r.finished_ms)},
              {"attempts", r.attempts},
              {"progress", to_json(shown_progress(r, live))}};
  if (r.summary) out["summary"] = to_json(*r.summary);
  if (r.error) out["error"] = to_json(*r.error);
  if (!r.annotation.empty()) out.update(to_json(r.annotation));
  if (r.status == JobStatus::running && cancel_requested) out["cancel_requested"] = true;
  return out;
}

}  // namespace otoc::server
