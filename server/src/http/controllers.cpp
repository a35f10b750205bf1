#include "controllers.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "api_paths.hpp"
#include "errors.hpp"
#include "ids.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/codec/json_text.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/codec/provenance.hpp"
#include "otoc/codec/schema.hpp"
#include "otoc/codec/sweep.hpp"
#include "otoc/cost.hpp"
#include "otoc/solver.hpp"
#include "stored_result.hpp"

namespace otoc::server {

using nlohmann::json;

namespace {

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

// application/json or application/<anything>+json, parameters allowed.
void require_json(const httplib::Request& req) {
  auto type = lower(req.get_header_value("Content-Type"));
  type = type.substr(0, type.find(';'));
  while (!type.empty() && type.back() == ' ') type.pop_back();
  bool ok =
      type == "application/json" || (type.starts_with("application/") && type.ends_with("+json"));
  if (!ok)
    throw unsupported_media_type("expected Content-Type: application/json, got '" +
                                 req.get_header_value("Content-Type") + "'");
}

// The codec's strict reader: depth-limited (so that a deeply nested body
// cannot exhaust the stack of whatever walks it), no duplicate keys, nothing
// after the value, numbers in range; integral numbers read as integers, so
// that an Idempotency-Key's bodies compare by value (2 and 2.0 are one).
// codec::JsonTextError -> 400 naming the place, in the app's handler.
json parse_body(const httplib::Request& req) { return codec::parse_json_text(req.body); }

void send_json(httplib::Response& res, const json& body, int status) {
  res.status = status;
  res.set_content(dump(body), "application/json");
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

namespace {

// ?PARAM=a,b as values, each read by `parse`; a name it does not know is a
// 400 that lists the `known` ones.
template <typename T>
std::set<T> names_param(const httplib::Request& req, const char* param,
                        std::optional<T> (*parse)(std::string_view), const std::string& known) {
  std::set<T> out;
  for (const auto& s : split_list(req.get_param_value(param))) {
    auto v = parse(s);
    if (!v) throw bad_request(std::string(param) + " '" + s + "' is not one of " + known);
    out.insert(*v);
  }
  return out;
}

// ?include=spec: with each item's spec.
bool include_spec(const httplib::Request& req) {
  bool with_spec = false;
  for (const auto& what : split_list(req.get_param_value("include"))) {
    if (what != "spec") throw bad_request("include must be 'spec'");
    with_spec = true;
  }
  return with_spec;
}

}  // namespace

std::set<JobStatus> status_filter(const httplib::Request& req) {
  return names_param(req, "status", parse_job_status, job_status_names());
}

std::size_t list_limit(const httplib::Request& req) {
  if (!req.has_param("limit")) return 50;
  const auto v = req.get_param_value("limit");
  if (v.empty() || v.size() > 4 || !std::all_of(v.begin(), v.end(), ::isdigit) ||
      std::stoul(v) < 1 || std::stoul(v) > 1000)
    throw bad_request("limit must be an integer from 1 to 1000");
  return std::stoul(v);
}

std::string idempotency_key(const httplib::Request& req) {
  auto key = req.get_header_value("Idempotency-Key");
  if (key.size() > 255) throw bad_request("Idempotency-Key longer than 255 characters");
  return key;
}

namespace {

// Removes a dotted path ("trajectory.lambda") from a result document.
void erase_path(json& doc, const std::string& path) {
  json* node = &doc;
  std::stringstream in(path);
  std::vector<std::string> parts;
  for (std::string p; std::getline(in, p, '.');) parts.push_back(p);
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    if (!node->is_object() || !node->contains(parts[i])) return;
    node = &(*node)[parts[i]];
  }
  if (!parts.empty() && node->is_object()) node->erase(parts.back());
}

void require_job_id(const std::string& id) {
  if (!looks_like_job_id(id)) throw not_found("no job with id '" + id + "'");
}

// A job's view with its links (the service's views carry none).
json& linked(json& job) {
  const std::string self = job_path(job["id"].get<std::string>());
  job["links"] = {{"self", self}, {"result", self + "/result"}, {"events", self + "/events"}};
  return job;
}

std::string sse_frame(const StreamEvent& ev) {
  std::string out = std::string("event: ") + name(ev.kind) + "\n";
  if (ev.kind == EventKind::done)
    out += std::string("id: ") + kDoneEventId + "\n";
  else if (ev.seq)
    out += "id: " + std::to_string(*ev.seq) + "\n";
  if ((ev.kind == EventKind::status || ev.kind == EventKind::done) && ev.data.contains("id")) {
    json view = ev.data;
    out += "data: " + dump(linked(view)) + "\n\n";
  } else {
    out += "data: " + dump(ev.data) + "\n\n";
  }
  return out;
}

}  // namespace

Api::Api(JobService& jobs, SweepService& sweeps, Engine& engine, Metrics& metrics,
         const Config& config, HeavyReads& heavy)
    : jobs_(jobs),
      sweeps_(sweeps),
      engine_(engine),
      metrics_(metrics),
      config_(config),
      streams_(config.max_streams, config.max_streams_per_client),
      heavy_(heavy) {}

std::function<StopRequest()> Api::read_stop() const {
  return with_deadline(
      [] { return HttpServer::client_gone() ? StopRequest::cancel : StopRequest::none; },
      std::chrono::milliseconds(static_cast<std::int64_t>(config_.job_timeout * 1000)));
}

std::shared_ptr<void> Api::stream_slot(const httplib::Request& req) {
  if (stopping_) throw unavailable("shutting-down", "the server is shutting down", 5);
  std::string why;
  auto slot = streams_.take(req.remote_addr, &why);
  if (!slot) throw unavailable("too-many-streams", "too many event streams: " + why, 5);
  return slot;
}

std::chrono::milliseconds Api::keepalive() const {
  return std::chrono::milliseconds(static_cast<long>(config_.sse_keepalive * 1000));
}

void Api::register_routes(Router& r) {
  auto bind = [this](void (Api::*fn)(RequestContext&)) {
    return [this, fn](RequestContext& c) { (this->*fn)(c); };
  };
  r.add("POST", "/jobs", bind(&Api::submit_job));
  r.add("GET", "/jobs", bind(&Api::list_jobs));
  r.add("GET", "/jobs/{id}", bind(&Api::get_job));
  r.add("PATCH", "/jobs/{id}", bind(&Api::patch_job));
  r.add("DELETE", "/jobs/{id}", bind(&Api::delete_job));
  r.add("GET", "/jobs/{id}/result", bind(&Api::get_result));
  r.add("GET", "/jobs/{id}/spec", bind(&Api::get_spec));
  r.add("GET", "/jobs/{id}/events", bind(&Api::job_events));
  r.add("POST", "/sweeps", bind(&Api::submit_sweep));
  r.add("GET", "/sweeps", bind(&Api::list_sweeps));
  r.add("GET", "/sweeps/{id}", bind(&Api::get_sweep));
  r.add("DELETE", "/sweeps/{id}", bind(&Api::delete_sweep));
  r.add("GET", "/sweeps/{id}/points", bind(&Api::sweep_points));
  r.add("GET", "/sweeps/{id}/points/{index}", bind(&Api::sweep_point));
  r.add("GET", "/sweeps/{id}/points/{index}/result", bind(&Api::sweep_point_result));
  r.add("GET", "/sweeps/{id}/events", bind(&Api::sweep_events));
  r.add("POST", "/simulate", bind(&Api::simulate));
  r.add("POST", "/regime", bind(&Api::regime));
  r.add("GET", "/presets", bind(&Api::list_presets));
  r.add("GET", "/presets/{name}", bind(&Api::get_preset));
  r.add("GET", "/defaults", bind(&Api::defaults));
  r.add("GET", "/health", bind(&Api::health), /*public_route=*/true);
  r.add("GET", "/metrics", bind(&Api::metrics));
  r.add("GET", "/nodes", bind(&Api::nodes));
  r.add("GET", "/openapi.json", bind(&Api::openapi));
}

void Api::submit_job(RequestContext& c) {
  require_json(c.req);
  json body = parse_body(c.req);
  ProblemSpec spec = codec::parse_problem(codec::expand_preset(body, "solve"));
  const std::string key = idempotency_key(c.req);
  auto sub = jobs_.submit(body, spec, key);
  c.res.set_header("Location", job_path(sub.id));
  if (sub.replayed) c.res.set_header("Idempotent-Replayed", "true");
  send_json(c.res, linked(sub.status), 202);
}

namespace {

// A pointer of ?range= or ?sort=: into a job's spec as solved (its first
// member one of a spec's) or into its summary (/summary/J).
FactPointer fact_pointer(const std::string& param, const std::string& text) {
  auto refuse = [&](const std::string& why) -> FactPointer {
    throw bad_request(param + ": '" + text + "' " + why);
  };
  if (text.empty() || text[0] != '/') return refuse("is not a JSON pointer (it starts with /)");
  FactPointer p;
  p.text = text;
  try {
    p.at = json::json_pointer(text);
  } catch (const json::exception&) {
    return refuse("is not a JSON pointer");
  }
  static const std::set<std::string> roots = [] {
    std::set<std::string> out{"summary"};
    const json defaults = codec::defaults();
    for (const auto& [problem, spec] : defaults["problems"].items())
      for (const auto& [key, v] : spec.items()) out.insert(key);
    return out;
  }();
  const std::string root = text.substr(1, text.find('/', 1) - 1);
  if (!roots.count(root)) return refuse("points into neither a job's spec nor its /summary");
  return p;
}

double range_end(const std::string& text, const std::string& range) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (*end || !std::isfinite(v))
    throw bad_request("range: '" + range + "': '" + text + "' is not a number");
  return v;
}

// GET /jobs's filters and order. Lists are comma-separated and each name is
// checked; ?range=POINTER:LO:HI (either end may be left out) may repeat.
JobQuery job_query(const httplib::Request& req) {
  JobQuery q;
  q.statuses = status_filter(req);
  q.problems = names_param(req, "problem", parse_problem_kind, "incentive, propaganda, awareness");
  q.methods = names_param(req, "method", parse_solver_method, "hill_climb, lbfgsb");
  q.verdicts =
      names_param(req, "convergence", parse_convergence, "converged, not_converged, undetermined");
  q.tags = split_list(req.get_param_value("tag"));
  q.text = lower(req.get_param_value("q"));
  if (q.text.size() > 200) throw bad_request("q must be at most 200 characters");
  const std::size_t ranges = req.get_param_value_count("range");
  if (ranges > 20) throw bad_request("range: at most 20");
  for (std::size_t i = 0; i < ranges; ++i) {
    const std::string r = req.get_param_value("range", i);
    const auto hi = r.rfind(':');
    const auto lo = hi == std::string::npos || hi == 0 ? std::string::npos : r.rfind(':', hi - 1);
    if (lo == std::string::npos)
      throw bad_request("range: '" + r + "' is not POINTER:LO:HI (e.g. /game/theta:0.2:0.8)");
    JobQuery::Range range{fact_pointer("range", r.substr(0, lo)), {}, {}};
    if (const auto a = r.substr(lo + 1, hi - lo - 1); !a.empty()) range.lo = range_end(a, r);
    if (const auto b = r.substr(hi + 1); !b.empty()) range.hi = range_end(b, r);
    if (range.lo && range.hi && *range.lo > *range.hi)
      throw bad_request("range: '" + r + "' ends below its start");
    q.ranges.push_back(std::move(range));
  }
  if (req.has_param("sort")) q.sort = fact_pointer("sort", req.get_param_value("sort"));
  if (req.has_param("order")) {
    const auto order = req.get_param_value("order");
    if (order != "asc" && order != "desc") throw bad_request("order must be asc or desc");
    if (!q.sort) throw bad_request("order needs sort (the newest come first otherwise)");
    q.ascending = order == "asc";
  }
  return q;
}

}  // namespace

void Api::list_jobs(RequestContext& c) {
  const JobQuery query = job_query(c.req);
  const std::size_t limit = list_limit(c.req);
  const bool with_spec = include_spec(c.req);
  json page = jobs_.list(query, limit, c.req.get_param_value("cursor"));
  for (auto& job : page["jobs"]) linked(job);
  if (!with_spec) return send_json(c.res, page);
  // Streamed a job at a time, each stored spec (canonical JSON) spliced in
  // as it is: a page of large specs is never parsed or held whole. A job
  // deleted since the page was read is left out; a store gone ends it.
  struct State {
    json page;
    std::size_t next = 0, written = 0;
    std::shared_ptr<void> slot;  // one record (two bodies at most) and a piece
  };
  auto st = std::make_shared<State>(State{std::move(page), 0, 0, nullptr});
  st->slot = heavy_.take(8e6, "a list with every spec");
  c.res.set_chunked_content_provider(
      "application/json", [this, st](std::size_t, httplib::DataSink& sink) {
        const json& items = st->page["jobs"];
        std::string piece = st->next == 0 ? "{\"jobs\":[" : "";
        for (; piece.size() < 64 * 1024 && st->next < items.size(); ++st->next) try {
            std::string text = dump(items[st->next]);
            text.back() = ',';
            text += "\"spec\":" + jobs_.spec(items[st->next]["id"].get<std::string>()) + "}";
            piece += (st->written++ ? "," : "") + text;
          } catch (const HttpError& e) {
            if (e.status() != 404) return false;
          } catch (const std::exception&) {
            return false;
          }
        const bool last = st->next == items.size();
        if (last) piece += "],\"next_cursor\":" + dump(st->page["next_cursor"]) + "}";
        if (!piece.empty() && !sink.write(piece.data(), piece.size())) return false;
        if (last) sink.done();
        return true;
      });
}

void Api::patch_job(RequestContext& c) {
  require_job_id(c.param(0));
  require_json(c.req);
  json job = jobs_.annotate(c.param(0), parse_body(c.req));
  send_json(c.res, linked(job));
}

void Api::get_job(RequestContext& c) {
  require_job_id(c.param(0));
  bool finished = false;
  auto text = jobs_.status_text(c.param(0), finished);
  // The links where the view's sorted members have them, right after its
  // id: the cached text is sent without being parsed again (an id is of
  // ULID letters, nothing to escape).
  const std::string self = job_path(c.param(0)), id = "\"id\":\"" + c.param(0) + "\",";
  if (const auto at = text.find(id); at != std::string::npos)
    text.insert(at + id.size(), "\"links\":{\"events\":\"" + self + "/events\",\"result\":\"" +
                                    self + "/result\",\"self\":\"" + self + "\"},");
  if (!finished) c.res.set_header("Retry-After", "1");
  c.res.set_content(std::move(text), "application/json");
}

// ?fields=a,b keeps only those top-level members (J, theta and status always
// stay); ?exclude=a,b.c drops members, dotted paths reaching inside. With
// neither, the stored text is sent as it is.
//
// A result is stored compactly and recomputed on read (stored_result.hpp):
// ?fields= of J, theta and status only is answered from the summary in
// memory; otherwise the document is written out in pieces (chunked), the
// projection applied to its small parts, never whole in memory, and the
// recomputation holds a heavy read's slot until the last piece is out.
void Api::get_result(RequestContext& c) {
  require_job_id(c.param(0));
  auto fields = split_list(c.req.get_param_value("fields"));
  auto exclude = split_list(c.req.get_param_value("exclude"));
  // The members a result can have, as its schema names them.
  static const json members = codec::schemas()["SolveResult"]["properties"];
  for (const auto& f : fields)
    if (!members.contains(f)) throw bad_request("fields: a result has no member '" + f + "'");
  for (const auto& path : exclude) {
    if (path == "J" || path == "theta" || path == "status")
      throw bad_request("exclude: " + path + " always stays (as do J, theta and status)");
    if (!members.contains(path.substr(0, path.find('.'))))
      throw bad_request("exclude: a result has no member '" + path.substr(0, path.find('.')) + "'");
  }
  const bool head_only =
      !fields.empty() && exclude.empty() && std::all_of(fields.begin(), fields.end(), [](auto& f) {
        return f == "J" || f == "theta" || f == "status";
      });
  if (head_only)
    if (auto head = jobs_.result_head(c.param(0))) return send_json(c.res, *head);
  auto project = [fields, exclude](json& doc) {
    if (!fields.empty()) {
      json kept = json::object();
      for (const char* always : {"J", "theta", "status"})
        if (doc.contains(always)) kept[always] = doc[always];
      for (const auto& f : fields)
        if (doc.contains(f)) kept[f] = doc[f];
      doc = std::move(kept);
    }
    for (const auto& path : exclude) erase_path(doc, path);
  };
  const ProblemSpec spec = codec::parse_problem(json::parse(jobs_.spec(c.param(0))));
  // Where the result comes from: this build, and the spec the job solved.
  const codec::Provenance provenance = codec::provenance(spec);
  // Its replay's memory, by the solve's own estimate (one start's).
  std::shared_ptr<void> slot =
      heavy_.take(estimate_cost(spec, 1).peak_bytes, "a job's result recomputed");
  JobResult result;
  try {
    result = jobs_.result(c.param(0));
  } catch (const HttpError& e) {
    // A job cancelled before it ran, or before its first iterate, has no
    // result, and never will.
    if (e.status() != 404) throw;
    json st = jobs_.status(c.param(0));
    if (st.value("status", "") != "cancelled" || st.contains("summary")) throw;
    auto gone =
        conflict("job " + c.param(0) + " was cancelled before " +
                 (st.value("started_at", json()).is_null() ? "it ran" : "its first iterate") +
                 "; it has no result");
    gone.extra["job_status"] = "cancelled";
    throw gone;
  }
  if (!result.solution) {  // stored whole, before compact results: small
    if (fields.empty() && exclude.empty())
      return c.res.set_content(std::move(result.legacy), "application/json");
    json doc = json::parse(result.legacy);
    project(doc);
    return send_json(c.res, doc);
  }
  std::shared_ptr<ResultWriter> writer;
  if (fields.empty() && exclude.empty())
    writer = std::make_shared<ResultWriter>(std::move(result.solution), provenance,
                                            result.gradient_norm_known);
  else
    writer = std::make_shared<ResultWriter>(std::move(result.solution), provenance,
                                            result.gradient_norm_known, project);
  c.res.set_chunked_content_provider(
      "application/json", [writer, slot](std::size_t, httplib::DataSink& sink) {
        std::string piece;
        // A few pieces per write: fewer, larger chunks.
        while (piece.size() < 64 * 1024 && writer->next(piece)) {
        }
        if (!piece.empty() && !sink.write(piece.data(), piece.size())) return false;
        if (piece.empty()) sink.done();
        return true;
      });
}

// The spec as it is solved (every default filled in), so a client that did
// not submit the job can reopen it.
void Api::get_spec(RequestContext& c) {
  require_job_id(c.param(0));
  c.res.set_content(jobs_.spec(c.param(0)), "application/json");
}

// Optional Last-Event-ID: the decimal id of the last event a client saw.
std::optional<std::uint64_t> last_event_id(const httplib::Request& req) {
  const auto v = req.get_header_value("Last-Event-ID");
  if (v.empty() || v.size() > 19 || !std::all_of(v.begin(), v.end(), ::isdigit))
    return std::nullopt;
  return std::stoull(v);
}

// One event stream holds its connection's thread while it lasts: threads
// start on demand (http_server.hpp) and streams are capped, in all and per
// client address, so streams never starve polls. A stream wakes at least
// every second, and writes a comment after `keepalive` without an event.
void Api::job_events(RequestContext& c) {
  require_job_id(c.param(0));
  struct State {
    std::shared_ptr<void> slot;
    std::uint64_t seq = 0;
    std::string pending;  // frames produced but not yet written
    bool more = true;
    std::chrono::steady_clock::time_point last_write;
  };
  auto state = std::make_shared<State>();
  state->slot = stream_slot(c.req);  // 503 beyond the caps
  std::vector<StreamEvent> first;
  state->more = jobs_.open_events(c.param(0), last_event_id(c.req), state->seq,
                                  first);  // 404 here, not mid-stream
  // A reconnect that saw `done` (its id) to a job that has ended: 204, which
  // tells an EventSource to stop rather than reconnect every retry forever.
  // A number never does: it is one node's, and may be past another's end.
  if (!state->more && c.req.get_header_value("Last-Event-ID") == kDoneEventId && !first.empty() &&
      first.back().kind == EventKind::done) {
    c.res.status = 204;
    return;
  }
  state->pending = "retry: 2000\n\n";
  for (const auto& ev : first) state->pending += sse_frame(ev);

  c.res.set_header("Cache-Control", "no-cache");
  c.res.set_header("X-Accel-Buffering", "no");
  std::string id = c.param(0);
  JobService* jobs = &jobs_;
  const auto keepalive = this->keepalive();
  c.res.set_chunked_content_provider(
      "text/event-stream", [jobs, id, state, keepalive](std::size_t, httplib::DataSink& sink) {
        using namespace std::chrono;
        if (state->pending.empty() && state->more) {
          const auto quiet = steady_clock::now() - state->last_write;
          const auto wait = std::clamp(duration_cast<milliseconds>(keepalive - quiet),
                                       milliseconds(1), milliseconds(1000));
          std::vector<StreamEvent> evs;
          state->more = jobs->next_events(id, state->seq, wait, evs);
          for (const auto& ev : evs) state->pending += sse_frame(ev);
          // A comment now and then keeps proxies from closing a quiet stream
          // and finds clients that went away.
          if (evs.empty() && steady_clock::now() - state->last_write >= keepalive)
            state->pending = ": keep-alive\n\n";
        }
        if (!state->pending.empty()) {
          if (!sink.write(state->pending.data(), state->pending.size())) return false;
          state->pending.clear();
          state->last_write = steady_clock::now();
        }
        if (!state->more) sink.done();
        return true;
      });
}

void Api::delete_job(RequestContext& c) {
  require_job_id(c.param(0));
  auto [what, st] = jobs_.cancel_or_delete(c.param(0));
  switch (what) {
    case Removal::cancelled: send_json(c.res, linked(st), 200); break;
    case Removal::cancelling: send_json(c.res, linked(st), 202); break;
    case Removal::deleted:
    case Removal::missing: c.res.status = 204; break;  // missing: a 404 was thrown
  }
}

void Api::simulate(RequestContext& c) {
  require_json(c.req);
  SimulationSpec spec =
      codec::parse_simulation(codec::expand_preset(parse_body(c.req), "simulate"));
  if (grid_intervals(spec.horizon, spec.dt) > kMaxSimulationIntervals)
    throw InvalidSpec(
        {{"/horizon", "horizon/dt may be at most " + std::to_string(kMaxSimulationIntervals) +
                          " steps here; run a longer simulation with the CLI (otoc simulate)"}});
  send_json(c.res, codec::to_json(otoc::simulate(spec), codec::provenance(spec)));
}

void Api::regime(RequestContext& c) {
  require_json(c.req);
  send_json(c.res, codec::regime_result(codec::parse_regime(parse_body(c.req))));
}

namespace {
json preset_json(const Preset& p, bool with_spec) {
  json out = {{"name", p.name},
              {"kind", p.kind},
              {"description", p.description},
              {"published_J", p.published_J ? json(*p.published_J) : json(nullptr)},
              {"published_theta", p.published_theta ? json(*p.published_theta) : json(nullptr)},
              {"paper_seconds", p.paper_seconds ? json(*p.paper_seconds) : json(nullptr)},
              {"links", {{"self", api_path("/presets/" + p.name)}}}};
  if (with_spec) out["spec"] = p.spec;
  return out;
}
}  // namespace

// ?include=spec: each with its spec, so that a client needs one request
// for all of them, not one per preset.
void Api::list_presets(RequestContext& c) {
  const bool with_spec = include_spec(c.req);
  json items = json::array();
  for (const auto& p : presets()) items.push_back(preset_json(p, with_spec));
  send_json(c.res, {{"presets", std::move(items)}});
}

void Api::defaults(RequestContext& c) { send_json(c.res, codec::defaults()); }

void Api::get_preset(RequestContext& c) {
  const Preset* p = find_preset(c.param(0));
  if (!p) throw not_found("no preset named '" + c.param(0) + "'");
  send_json(c.res, preset_json(*p, true));
}

void Api::health(RequestContext& c) {
  bool store_ok = engine_.healthy();
  double uptime =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  // A 503 says when to ask again, as the other 503s do: a stopping server is
  // gone in seconds (its successor answers), a store reconnects sooner.
  if (stopping_) {
    c.res.set_header("Retry-After", "5");
    send_json(c.res,
              {{"status", "stopping"},
               {"version", OTOC_VERSION},
               {"detail", "shutting down: no new jobs; running ones are finishing"}},
              503);
    return;
  }
  json body = {{"status", store_ok ? "ok" : "degraded"},
               {"version", OTOC_VERSION},
               {"store", store_ok ? "ok" : "unavailable"},
               {"uptime_s", uptime},
               {"workers", engine_.node().workers},
               {"queue_depth", jobs_.queue_depth()},
               {"running", jobs_.running()}};
  body["node"] = node_json();
  if (!store_ok) c.res.set_header("Retry-After", "2");
  send_json(c.res, body, store_ok ? 200 : 503);
}

json Api::node_json() const {
  const NodeOptions& o = engine_.node();
  json node = {{"id", o.node_id}, {"role", o.role}, {"workers", o.workers}};
  if (o.lease_seconds > 0) node["lease_seconds"] = o.lease_seconds;  // leases that can run out
  node["store"] = engine_.store_name();
  return node;
}

void Api::nodes(RequestContext& c) {
  json out = json::array();
  for (const NodeRow& n : engine_.nodes())
    out.push_back({{"id", n.id},
                   {"role", n.role},
                   {"workers", n.workers},
                   {"lease_seconds", n.lease_seconds},
                   {"started_ms", n.started_ms},
                   {"heartbeat_ms", n.heartbeat_ms},
                   {"running", n.running},
                   {"self", n.self}});
  send_json(c.res, {{"nodes", std::move(out)}});
}

void Api::metrics(RequestContext& c) {
  const json node = node_json();
  c.res.set_content(
      metrics_.render({node["id"], node["role"], node["store"]}, jobs_.queue_depth(),
                      jobs_.running(), engine_.node().workers, sweeps_.counts_by_status()),
      "text/plain; version=0.0.4; charset=utf-8");
}

void Api::openapi(RequestContext& c) { c.res.set_content(openapi_document(), "application/json"); }

}  // namespace otoc::server
