// The sweep routes: POST/GET/DELETE /sweeps, the table of points, one point
// and its result, and a progress stream.
#include <algorithm>
#include <cctype>
#include <string>

#include "api_paths.hpp"
#include "controllers.hpp"
#include "errors.hpp"
#include "ids.hpp"
#include "otoc/codec/sweep.hpp"

namespace otoc::server {

using nlohmann::json;

namespace {

void require_sweep_id(const std::string& id) {
  if (!looks_like_job_id(id)) throw not_found("no sweep with id '" + id + "'");
}

std::size_t point_index(const std::string& text) {
  if (text.empty() || text.size() > 9 || !std::all_of(text.begin(), text.end(), ::isdigit))
    throw not_found("no point '" + text + "': a point is its index, 0, 1, ...");
  return std::stoul(text);
}

bool wants_csv(const httplib::Request& req) {
  const auto format = req.get_param_value("format");
  if (format == "csv") return true;
  if (!format.empty() && format != "json")
    throw bad_request("format must be json or csv, not '" + format + "'");
  return format.empty() && req.get_header_value("Accept").find("text/csv") != std::string::npos;
}

// A sweep's view with its links; a list's items each with theirs.
json& linked(json& sweep) {
  const std::string self = api_path("/sweeps/") + sweep["id"].get<std::string>();
  sweep["links"] = {{"self", self}, {"points", self + "/points"}, {"events", self + "/events"}};
  return sweep;
}

// Progress events at most this often: a big sweep finishes points far
// faster than a client wants to redraw.
constexpr auto kProgressInterval = std::chrono::milliseconds(250);

}  // namespace

void Api::submit_sweep(RequestContext& c) {
  require_json(c.req);
  json body = parse_body(c.req);
  codec::Sweep sweep = codec::parse_sweep(body);  // InvalidSpec -> 422 with the axis pointers
  const std::string key = idempotency_key(c.req);
  auto sub = sweeps_.submit(body, std::move(sweep), key);
  c.res.set_header("Location", api_path("/sweeps/") + sub.id);
  if (sub.replayed) c.res.set_header("Idempotent-Replayed", "true");
  send_json(c.res, linked(sub.status), 202);
}

void Api::list_sweeps(RequestContext& c) {
  const std::set<JobStatus> statuses = status_filter(c.req);
  const std::size_t limit = list_limit(c.req);
  auto cursor = c.req.get_param_value("cursor");
  if (!cursor.empty() && !looks_like_job_id(cursor))
    throw bad_request("cursor must be the next_cursor of an earlier page");
  json page = sweeps_.list(statuses, limit, cursor);
  for (auto& sweep : page["sweeps"]) linked(sweep);
  send_json(c.res, page);
}

void Api::get_sweep(RequestContext& c) {
  require_sweep_id(c.param(0));
  json body = sweeps_.status(c.param(0));
  if (!is_finished(*parse_job_status(body["status"].get<std::string>())))
    c.res.set_header("Retry-After", "1");
  send_json(c.res, linked(body));
}

void Api::delete_sweep(RequestContext& c) {
  require_sweep_id(c.param(0));
  auto [what, body] = sweeps_.cancel_or_delete(c.param(0));
  if (what == Removal::deleted)
    c.res.status = 204;
  else
    send_json(c.res, linked(body), 200);
}

void Api::sweep_points(RequestContext& c) {
  require_sweep_id(c.param(0));
  const auto columns = split_list(c.req.get_param_value("columns"));
  const bool csv = wants_csv(c.req);
  std::shared_ptr<void> slot;  // held until the table's last piece is out
  auto pieces = std::make_shared<SweepService::Pieces>(
      sweeps_.table(c.param(0), columns, csv,
                    [&](double bytes) { slot = heavy_.take(bytes, "a sweep's table"); }));
  c.res.set_chunked_content_provider(
      csv ? "text/csv; charset=utf-8" : "application/json",
      [pieces, slot](std::size_t, httplib::DataSink& sink) {
        std::string piece;
        while (piece.size() < 64 * 1024 && (*pieces)(piece)) {
        }
        if (!piece.empty() && !sink.write(piece.data(), piece.size())) return false;
        if (piece.empty()) sink.done();
        return true;
      });
}

void Api::sweep_point(RequestContext& c) {
  require_sweep_id(c.param(0));
  const std::size_t index = point_index(c.param(1));
  json point = sweeps_.point(c.param(0), index);
  const std::string sweep = api_path("/sweeps/") + c.param(0);
  const std::string self = sweep + "/points/" + std::to_string(index);
  point["links"] = {{"self", self}, {"result", self + "/result"}, {"sweep", sweep}};
  send_json(c.res, point);
}

void Api::sweep_point_result(RequestContext& c) {
  require_sweep_id(c.param(0));
  std::shared_ptr<void> slot;  // held while a keep = summary point is solved again
  c.res.set_content(
      sweeps_.point_result(
          c.param(0), point_index(c.param(1)),
          [&](double bytes) { slot = heavy_.take(bytes, "a sweep point's result solved again"); },
          read_stop()),
      "application/json");
}

void Api::sweep_events(RequestContext& c) {
  require_sweep_id(c.param(0));
  struct State {
    std::shared_ptr<void> slot;  // the stream caps, shared with job streams
    std::string last;            // the status body last sent
    bool first = true, over = false;
    std::uint64_t next_id = 1;
    std::chrono::steady_clock::time_point last_write;
  };
  auto state = std::make_shared<State>();
  sweeps_.status(c.param(0));  // 404 here, not mid-stream
  // Progress events are snapshots, numbered on from the Last-Event-ID a
  // client reconnects with; done's id is "done", and a reconnect that saw it
  // gets 204, which tells an EventSource to stop.
  const std::string last_seen = c.req.get_header_value("Last-Event-ID");
  if (last_seen == kDoneEventId && sweeps_.finished(c.param(0))) {
    c.res.status = 204;
    return;
  }
  if (!last_seen.empty() && last_seen.size() < 19 &&
      std::all_of(last_seen.begin(), last_seen.end(), ::isdigit))
    state->next_id = std::stoull(last_seen) + 1;
  state->slot = stream_slot(c.req);  // 503 beyond the caps
  c.res.set_header("Cache-Control", "no-cache");
  c.res.set_header("X-Accel-Buffering", "no");
  SweepService* sweeps = &sweeps_;
  std::string id = c.param(0);
  const auto keepalive = this->keepalive();
  c.res.set_chunked_content_provider(
      "text/event-stream", [sweeps, id, state, keepalive](std::size_t, httplib::DataSink& sink) {
        if (state->over) {
          sink.done();
          return true;
        }
        if (!state->first) sweeps->wait_finished(kProgressInterval);
        std::string frame = state->first ? "retry: 2000\n\n" : "";
        state->first = false;
        try {
          json status = sweeps->status(id, false);
          std::string text = dump(linked(status));
          if (sweeps->finished(id)) {
            frame += std::string("event: done\nid: ") + kDoneEventId + "\ndata: " + text + "\n\n";
            state->over = true;
          } else if (text != state->last) {
            frame += "event: progress\nid: " + std::to_string(state->next_id++) +
                     "\ndata: " + text + "\n\n";
          }
          state->last = std::move(text);
        } catch (const HttpError&) {  // deleted meanwhile
          frame += "event: deleted\ndata: {}\n\n";
          state->over = true;
        }
        const auto now = std::chrono::steady_clock::now();
        if (frame.empty() && now - state->last_write >= keepalive) frame = ": keep-alive\n\n";
        if (!frame.empty()) {
          if (!sink.write(frame.data(), frame.size())) return false;
          state->last_write = now;
        }
        if (state->over) sink.done();
        return true;
      });
}

}  // namespace otoc::server
