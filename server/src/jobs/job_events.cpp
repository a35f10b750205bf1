// The job service's event streams. A stream follows the job's entry: while
// this node runs the job its ring is fed by the run; otherwise the stream
// reads the job's status from the engine when there is no news (at least
// every second), and the node running it relays its events into the ring
// while this node keeps watching it (kWatchChannel, a keepalive with every
// kWatchEvery of the stream's calls). A run claimed here takes over the
// entry a stream follows, ring and all.
#include <algorithm>

#include <spdlog/spdlog.h>

#include "errors.hpp"
#include "job_entry.hpp"
#include "jobs.hpp"
#include "otoc/codec/codec.hpp"

namespace otoc::server {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

// An iterate as codec::to_json(IterationRecord) wrote it, for a followed
// job's progress (the ring relays the event's JSON as it came).
std::optional<IterationRecord> relayed_iterate(const json& j) {
  try {
    return codec::parse_iteration(j);
  } catch (const std::exception&) {
    return std::nullopt;  // another node's, unreadable here: no progress shown
  }
}

// A stream's first events from the ring. With Last-Event-ID: every event
// after it, also once the job has ended, so that a reconnect gets what it
// missed; without: a running job's attempt from its start. Else, or when
// the ring no longer holds them, the status.
void opening_events(const EventRing& ring, std::optional<std::uint64_t> last_event_id, bool running,
                    bool stopping, const json& view, std::vector<StreamEvent>& out) {
  bool replayed = false;
  if (!stopping) {
    if (last_event_id)
      replayed = *last_event_id <= ring.last_seq() && ring.since(*last_event_id, out);
    else if (running)
      replayed = ring.from_start(out);
  }
  if (!replayed) out.push_back({EventKind::status, ring.last_seq(), view});
}

// The stream's last event when the job has ended, with the id kDoneEventId:
// a client that saw it and reconnects is told to stop (204), on any node.
StreamEvent done_event(json view) { return {EventKind::done, std::nullopt, std::move(view)}; }

StreamEvent shutdown_event() {
  return {EventKind::shutdown,
          std::nullopt,
          {{"detail", "the server is shutting down; reconnect later"}}};
}

}  // namespace

JobService::JobPtr JobService::follow(const std::string& id) {
  auto& entry = jobs_[id];
  if (!entry) entry = std::make_shared<Job>();
  entry->used = Clock::now();
  return entry;
}

bool JobService::open_events(const std::string& id, std::optional<std::uint64_t> last_event_id,
                             std::uint64_t& seq, std::vector<StreamEvent>& out) {
  JobPtr followed;
  {
    std::lock_guard lock(mu_);
    auto it = jobs_.find(id);
    if (it == jobs_.end() || !it->second->here) {
      followed = follow(id);
    } else {
      Job& job = *it->second;
      job.used = Clock::now();
      opening_events(job.events, last_event_id, true, stop_streams_, job.view(), out);
      seq = job.events.last_seq();
    }
  }
  if (followed) return followed_events(followed, id, seq, last_event_id, {}, out);
  // What comes now (shutdown) without waiting.
  return next_events(id, seq, std::chrono::milliseconds(0), out);
}

bool JobService::next_events(const std::string& id, std::uint64_t& seq,
                             std::chrono::milliseconds wait, std::vector<StreamEvent>& out) {
  JobPtr entry;
  {
    std::lock_guard lock(mu_);
    entry = follow(id);
  }
  return followed_events(entry, id, seq, std::nullopt, wait, out);
}

bool JobService::followed_events(const JobPtr& job, const std::string& id, std::uint64_t& seq,
                                 std::optional<std::optional<std::uint64_t>> opening,
                                 std::chrono::milliseconds wait, std::vector<StreamEvent>& out) {
  const bool first = opening.has_value();
  bool ask = false;  // a keepalive is due: this stream's calls are the watch's heartbeat
  // Asks whichever node runs the job, now or later, to relay it here.
  auto keep_watching = [&] {
    if (!ask) return;
    try {
      engine_.relay(kWatchChannel, {id + " " + engine_.node().node_id});
    } catch (const std::exception& e) {
      spdlog::debug("cannot ask for job {}'s events: {}", id, e.what());
      std::lock_guard lock(mu_);
      job->asked = {};  // the next call asks again
    }
  };
  {
    std::unique_lock lock(mu_);
    const auto now = Clock::now();
    if (!job->here && (job->asked == Clock::time_point{} || now - job->asked >= kWatchEvery)) {
      job->asked = now;
      ask = true;
    }
    if (!first) {
      const auto start = job->events.last_seq();
      const bool was_here = job->here;
      auto gone = [&] {
        auto it = jobs_.find(id);
        return it == jobs_.end() || it->second != job;
      };
      cv_events_.wait_for(lock, was_here ? wait : std::min(wait, std::chrono::milliseconds(1000)),
                          [&] {
                            return job->events.last_seq() > seq || job->here != was_here ||
                                   job->remote_ended || stop_streams_ || gone();
                          });
      if (seq > job->events.last_seq()) seq = job->events.last_seq();  // not this ring's
      // A stream too far behind gets the current state in place of what it missed.
      if (!job->events.since(seq, out))
        out.push_back({EventKind::status, job->events.last_seq(), job->view()});
      seq = job->events.last_seq();
      if (stop_streams_) {
        out.push_back(shutdown_event());
        return false;
      }
      if (!gone()) {
        // This node's run, or its end written here: no need to ask the engine.
        if (is_finished(job->record.status)) {
          out.push_back(done_event(job->view()));
          return false;
        }
        if (job->here) return true;
        // News arrived and the job goes on elsewhere.
        if (job->events.last_seq() > start && !job->remote_ended) {
          lock.unlock();
          keep_watching();
          return true;
        }
      }
    }
  }
  auto j = engine_.job(id);
  {
    std::lock_guard lock(mu_);
    if (!j) {
      if (auto it = jobs_.find(id); it != jobs_.end() && it->second == job && !job->here)
        jobs_.erase(it);
      if (first) throw not_found("no job with id '" + id + "'");
      out.push_back({EventKind::deleted, std::nullopt, {{"id", id}}});
      return false;
    }
    if (job->here) return true;  // claimed here meanwhile: its ring carries on
    json view = view_of(*j, job->live);
    if (first) {
      // As open_events for a run of this node, from this ring (another
      // stream here follows it, or this node ran it); the owner's replay
      // follows.
      opening_events(job->events, *opening, j->record.status == JobStatus::running, stop_streams_,
                     view, out);
      seq = job->events.last_seq();
      if (stop_streams_) {
        out.push_back(shutdown_event());
        return false;
      }
    }
    if (is_finished(j->record.status)) {
      out.push_back(done_event(std::move(view)));
      return false;
    }
    job->remote_ended = false;  // ended one run, not the job: it was queued again
  }
  keep_watching();
  return true;
}

void JobService::publish(const Job& job, std::uint64_t seq, EventKind kind, const json& data,
                         bool replay) {
  auto it = watchers_.find(job.record.id);
  if (it == watchers_.end()) return;  // no node streams it: nothing to send (the common case)
  const auto now = Clock::now();
  if (std::none_of(it->second.begin(), it->second.end(),
                   [&](const auto& node) { return node.second > now; }))
    return;
  send({job.record.id, job.token, seq, kind, data, replay, false});
}

void JobService::publish_end(const std::string& id, std::int64_t run) {
  if (watchers_.count(id)) send({id, run, 0, EventKind::status, nullptr, false, true});
}

void JobService::send(Outgoing out) {
  {
    std::lock_guard lock(outbox_mu_);
    outbox_.push_back(std::move(out));
    if (!publisher_.joinable()) publisher_ = std::thread([this] { publish_loop(); });
  }
  cv_outbox_.notify_one();
}

void JobService::publish_loop() {
  for (;;) {
    std::vector<Outgoing> batch;
    {
      std::unique_lock lock(outbox_mu_);
      cv_outbox_.wait(lock, [&] { return !outbox_.empty() || stop_publish_; });
      if (outbox_.empty()) return;  // stopping, and everything was sent
    }
    // A few ms more gathers a job's iterations into one NOTIFY: one
    // database write per batch, well inside the ~100 ms a watcher may lag.
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    {
      std::lock_guard lock(outbox_mu_);
      batch.swap(outbox_);
    }
    // One payload per job and batch (a replay and live events apart), split
    // below the payload limit, in the outbox's order.
    struct Open {
      std::string text;  // "<id>\n{...,"events":[" and the events so far
      bool replay = false, empty = true;
    };
    std::vector<std::string> payloads;
    std::map<std::pair<std::string, std::int64_t>, Open> open;  // (id, run) -> being filled
    auto close = [&](auto it, bool end) {
      payloads.push_back(std::move(it->second.text) + "],\"end\":" + (end ? "true" : "false") +
                         "}");
      open.erase(it);
    };
    for (auto& e : batch) {
      auto it = open.find({e.id, e.run});
      std::string event;
      if (!e.end) {
        event = dump({{"seq", e.seq}, {"kind", name(e.kind)}, {"data", std::move(e.data)}});
        if (event.size() + e.id.size() + 100 > kMaxPayload)
          continue;  // cannot be relayed; watchers re-read the status
        if (it != open.end() && (it->second.replay != e.replay ||
                                 it->second.text.size() + event.size() + 20 > kMaxPayload)) {
          close(it, false);
          it = open.end();
        }
      }
      if (it == open.end())
        it = open.emplace(std::make_pair(e.id, e.run),
                          Open{e.id + "\n{\"run\":" + std::to_string(e.run) +
                                   ",\"replay\":" + (e.replay ? "true" : "false") + ",\"events\":[",
                               e.replay, true})
                 .first;
      if (e.end) {
        close(it, true);
        continue;
      }
      if (!it->second.empty) it->second.text += ',';
      it->second.text += event;
      it->second.empty = false;
    }
    while (!open.empty()) close(open.begin(), false);
    try {
      engine_.relay(kEventsChannel, payloads);
    } catch (const std::exception& e) {
      spdlog::debug("cannot relay {} event batch(es): {}", payloads.size(), e.what());
    }
  }
}

void JobService::relayed(const std::string& channel, const std::string& payload) {
  if (channel == kWatchChannel) watch_heard(payload);
  if (channel == kEventsChannel) relay_heard(payload);
}

void JobService::watch_heard(const std::string& payload) {
  const auto space = payload.find(' ');
  if (space == std::string::npos) return;
  const std::string id = payload.substr(0, space), node = payload.substr(space + 1);
  if (node == engine_.node().node_id) return;  // its own keepalive
  const auto now = Clock::now();
  std::lock_guard lock(mu_);
  // Other nodes' watches whose keepalives stopped: their streams are gone.
  for (auto it = watchers_.begin(); it != watchers_.end();) {
    std::erase_if(it->second, [&](const auto& n) { return n.second < now; });
    it = it->second.empty() ? watchers_.erase(it) : std::next(it);
  }
  auto& until = watchers_[id][node];
  const bool fresh = until < now;
  until = now + kWatchExpiry;
  auto it = jobs_.find(id);
  // Not this node's run (yet: a claim relays it from its first event), or
  // relayed already.
  if (!fresh || it == jobs_.end() || !it->second->here) return;
  // A new watcher: what the ring holds, then (queued after it, under the
  // same lock) the live events.
  std::vector<StreamEvent> held;
  it->second->events.held(held);
  for (const auto& e : held) publish(*it->second, e.seq.value_or(0), e.kind, e.data, true);
}

void JobService::relay_heard(const std::string& payload) {
  const auto newline = payload.find('\n');
  if (newline == std::string::npos) return;
  const std::string id = payload.substr(0, newline);
  auto followed = [&] {
    auto it = jobs_.find(id);
    return it != jobs_.end() && !it->second->here ? it->second : nullptr;
  };
  {
    std::lock_guard lock(mu_);
    if (!followed()) return;  // nobody here follows it: not even parsed
  }
  json p = json::parse(payload.begin() + static_cast<std::ptrdiff_t>(newline) + 1, payload.end(),
                       nullptr, false);
  if (!p.is_object() || !p.contains("run") || !p["run"].is_number_integer()) return;
  const auto run = p["run"].get<std::int64_t>();
  auto flag = [&](const char* key) { return p.contains(key) && p[key] == true; };
  const bool replay = flag("replay");
  {
    std::lock_guard lock(mu_);
    JobPtr entry = followed();
    if (!entry) return;
    Job& shadow = *entry;
    if (run < shadow.remote_run) return;  // an earlier run's, late
    if (run > shadow.remote_run) {        // a new run (on this owner or another)
      shadow.remote_run = run;
      shadow.remote_seq = 0;
    }
    if (p.contains("events") && p["events"].is_array())
      for (auto& e : p["events"]) {
        if (!e.is_object() || !e.contains("seq") || !e["seq"].is_number_unsigned()) continue;
        const auto s = e["seq"].get<std::uint64_t>();
        // What the ring has already: a replay overlapping the live events, or
        // one for another node's watch.
        if (s <= shadow.remote_seq) continue;
        // Until a replay (or the run's first event) starts the ring, live
        // events relayed for another watcher are left out: taken, they would
        // make the older events of this node's replay look old.
        if (!replay && shadow.remote_seq == 0 && s != 1) continue;
        const std::string kind = e.value("kind", "");
        for (EventKind k : {EventKind::status, EventKind::iteration, EventKind::restart})
          if (kind == name(k)) {
            if (k == EventKind::iteration) {
              shadow.live.iterate = relayed_iterate(e["data"]);
            } else if (k == EventKind::restart) {
              shadow.live.iterate.reset();
              ++shadow.live.restarts;
            } else {
              shadow.live.iterate.reset();
              shadow.live.restarts = 0;
            }
            shadow.events.push(k, std::move(e["data"]));
            shadow.remote_seq = s;
          }
      }
    if (flag("end")) shadow.remote_ended = true;
  }
  cv_events_.notify_all();
}

}  // namespace otoc::server
