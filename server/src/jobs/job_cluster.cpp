// The job service with a Cluster (cluster.hpp): many nodes on one PostgreSQL
// database. The database is the queue and the record of every job; this
// node holds in memory only the jobs its workers run (their live progress
// and event rings), and reads every other job from the database. Workers
// claim jobs, a heartbeat keeps their leases (and hears of cancels and lost
// leases), housekeeping rescues expired leases on one node at a time, and a
// LISTEN connection wakes idle workers when a job is queued anywhere.
#include <algorithm>

#include <spdlog/spdlog.h>

#include "errors.hpp"
#include "ids.hpp"
#include "job_entry.hpp"
#include "jobs.hpp"
#include "otoc/codec/codec.hpp"

namespace otoc::server {

using nlohmann::json;

namespace {

int iterations_in(const std::string& spec_text) {
  json spec = json::parse(spec_text, nullptr, false);
  const json::json_pointer k("/solver/iterations");
  return spec.contains(k) && spec[k].is_number_integer() ? spec[k].get<int>() : 0;
}

// A failed idempotent insert: the key's unique constraint, not the connection.
bool duplicate_key(const StoreError& e) {
  return std::string(e.what()).find("idempotency_key") != std::string::npos;
}

// An iterate as codec::to_json(IterationRecord) wrote it, for a watched
// job's progress (the ring relays the event's JSON as it came).
std::optional<IterationRecord> relayed_iterate(const json& j) {
  if (!j.is_object() || !j.value("k", json()).is_number_integer()) return std::nullopt;
  IterationRecord r;
  r.k = j["k"].get<int>();
  r.J = j.value("J", 0.0);
  r.theta = j.value("theta", 0.0);
  if (j.contains("step") && j["step"].is_number()) r.step = j["step"].get<double>();
  if (j.contains("backtracks") && j["backtracks"].is_number_integer())
    r.backtracks = j["backtracks"].get<int>();
  return r;
}

}  // namespace

json JobService::cluster_view(const ClusterJob& j) const {
  Progress live;
  live.iterations = j.record.summary ? j.record.summary->iterations : iterations_in(j.record.spec);
  return status_json(j.record, live, j.cancel_requested);
}

std::optional<ClusterJob> JobService::cluster_find(const std::string& id, JobPtr& local) const {
  {
    std::lock_guard lock(mu_);
    if (auto it = jobs_.find(id); it != jobs_.end()) {
      local = it->second;
      return std::nullopt;
    }
  }
  auto j = cluster_->job(id);
  if (!j) throw not_found("no job with id '" + id + "'");
  return j;
}

Submission JobService::cluster_submit(JobRecord r, const ProblemSpec& spec) {
  const std::string key = r.idempotency_key;
  auto replay = [&](const ClusterJob& earlier) -> Submission {
    if (earlier.record.request != r.request) throw key_reused(key, "job", earlier.record.id);
    return {cluster_view(earlier), earlier.record.id, true};
  };
  // The key's unique constraint decides across nodes; a read first spares
  // the common replay a failed insert.
  if (!key.empty())
    if (auto earlier = cluster_->job_by_key(key)) return replay(*earlier);
  cluster_admit();
  try {
    store_.insert(r);  // durable (and NOTIFYs the workers) before anyone hears of the id
  } catch (const StoreUnavailable&) {
    cluster_admitted(false);
    throw;
  } catch (const StoreError& e) {
    cluster_admitted(false);
    if (key.empty() || !duplicate_key(e)) throw;
    if (auto earlier = cluster_->job_by_key(key)) return replay(*earlier);
    throw key_first_failed();
  } catch (...) {
    cluster_admitted(false);
    throw;
  }
  cluster_admitted(true);
  metrics_.submitted();
  spdlog::info("job {} queued ({})", r.id, name(r.problem));
  Progress live;
  live.iterations = spec.solver.iterations;
  return {status_json(r, live, false), r.id, false};
}

// --queue-size against the database's queue, without a count per
// submission: the count is read at most every kQueueCountAge (by the
// submission that finds it stale), and this node adds what it accepted
// since and what it is committing now. Other nodes' submissions since the
// last count are not seen, so the bound may be passed by what they accept
// within kQueueCountAge; a node alone keeps it exactly.
void JobService::cluster_admit() {
  constexpr auto kQueueCountAge = std::chrono::milliseconds(100);
  const auto limit = static_cast<std::size_t>(options_.queue_size);
  std::unique_lock lock(admit_mu_);
  if (!admit_counting_ && std::chrono::steady_clock::now() - admit_counted_at_ >= kQueueCountAge) {
    admit_counting_ = true;
    const std::size_t accepted = admit_accepted_;
    lock.unlock();
    std::size_t queued = 0;
    try {
      queued = cluster_->queued(limit);  // counts at most `limit` index entries
    } catch (...) {
      lock.lock();
      admit_counting_ = false;
      throw;  // the database is unreachable: a 503, as the insert's would be
    }
    lock.lock();
    admit_counting_ = false;
    admit_queued_ = queued;
    // Accepted meanwhile may be in the count too: counted twice until the
    // next count, erring on the side of a full queue.
    admit_accepted_ -= accepted;
    admit_counted_at_ = std::chrono::steady_clock::now();
  }
  if (admit_queued_ + admit_accepted_ + admit_committing_ >= limit) {
    lock.unlock();
    refuse_full();
  }
  ++admit_committing_;
}

void JobService::cluster_admitted(bool committed) {
  std::lock_guard lock(admit_mu_);
  --admit_committing_;
  if (committed) ++admit_accepted_;
}

json JobService::cluster_list(const std::set<JobStatus>& statuses, std::size_t limit,
                              const std::string& cursor, bool with_spec) const {
  auto rows = cluster_->jobs(statuses, limit + 1, cursor);
  json items = json::array();
  json next = nullptr;
  std::lock_guard lock(mu_);
  for (const auto& row : rows) {
    if (items.size() == limit) {
      next = items.back()["id"];
      break;
    }
    auto it = jobs_.find(row.record.id);
    items.push_back(it != jobs_.end() ? it->second->view() : cluster_view(row));
    if (with_spec) items.back()["spec"] = json::parse(row.record.spec, nullptr, false);
  }
  return {{"jobs", std::move(items)}, {"next_cursor", std::move(next)}};
}

std::pair<Removal, json> JobService::cluster_cancel_or_delete(const std::string& id) {
  ClusterJob after;
  switch (cluster_->cancel_or_delete(id, after)) {
    case ClusterRemoval::missing: throw not_found("no job with id '" + id + "'");
    case ClusterRemoval::cancelled:
      metrics_.finished(JobStatus::cancelled, 0);
      spdlog::info("job {} cancelled while queued", id);
      return {Removal::cancelled, cluster_view(after)};
    case ClusterRemoval::cancelling: {
      spdlog::info("job {} cancel requested while running on {}", id, after.owner);
      std::unique_lock lock(mu_);
      if (auto it = jobs_.find(id); it != jobs_.end()) {
        it->second->cancel = true;  // ours: the solver polls this before every iteration
        return {Removal::cancelling, it->second->view()};
      }
      return {Removal::cancelling, cluster_view(after)};
    }
    case ClusterRemoval::deleted: break;
  }
  spdlog::info("job {} deleted", id);
  return {Removal::deleted, nullptr};
}

// Another node's job (or one no longer this node's): the events its owner
// relays (kEventsChannel) into a shadow entry's ring while this node keeps
// watching it (kWatchChannel), and its status and end from the database,
// read when the owner says a run ended, and every second without news (a
// relay is a best effort).
bool JobService::watched_events(const std::string& id, std::uint64_t& seq, bool first,
                                std::chrono::milliseconds wait, std::vector<StreamEvent>& out) {
  JobPtr shadow;
  bool ask = false;  // a keepalive is due: this stream's calls are the watch's heartbeat
  // Asks whichever node runs the job, now or later, to relay it here.
  auto keep_watching = [&] {
    if (!ask) return;
    try {
      cluster_->notify(kWatchChannel, {id + " " + cluster_->options().node_id});
    } catch (const std::exception& e) {
      spdlog::debug("cluster: cannot ask for job {}'s events: {}", id, e.what());
      std::lock_guard lock(mu_);
      if (auto it = watched_.find(id); it != watched_.end()) it->second.asked = {};  // next call
    }
  };
  {
    std::unique_lock lock(mu_);
    Watch& w = watched_[id];
    if (!w.shadow) w.shadow = std::make_shared<Job>();
    const auto now = std::chrono::steady_clock::now();
    w.used = now;
    if (w.asked == std::chrono::steady_clock::time_point{} || now - w.asked >= kWatchEvery) {
      w.asked = now;
      ask = true;
    }
    shadow = w.shadow;
    if (!first) {
      const auto start = shadow->events.last_seq();
      cv_events_.wait_for(lock, std::min(wait, std::chrono::milliseconds(1000)), [&] {
        return shadow->events.last_seq() > seq || shadow->remote_ended || stop_streams_;
      });
      if (seq > shadow->events.last_seq()) seq = shadow->events.last_seq();  // not this ring's
      shadow->events.since(seq, out);  // a stream too far behind gets the status below
      seq = shadow->events.last_seq();
      if (stop_streams_) {
        out.push_back({EventKind::shutdown,
                       std::nullopt,
                       {{"detail", "the server is shutting down; reconnect later"}}});
        return false;
      }
      // News arrived and the job goes on: no need to ask the database.
      if (shadow->events.last_seq() > start && !shadow->remote_ended) {
        lock.unlock();
        keep_watching();
        return true;
      }
    }
  }
  auto j = cluster_->job(id);
  {
    std::lock_guard lock(mu_);
    if (!j) {
      watched_.erase(id);
      if (first) throw not_found("no job with id '" + id + "'");
      out.push_back({EventKind::deleted, std::nullopt, {{"id", id}}});
      return false;
    }
    Progress live = shadow->live;
    live.iterations =
        j->record.summary ? j->record.summary->iterations : iterations_in(j->record.spec);
    json view = status_json(j->record, live, j->cancel_requested);
    if (first) {
      // As open_events for a job of this node: the run's events from its
      // start when the shadow ring has them (another stream here watches
      // it), else the status; the owner's replay follows.
      if (j->record.status != JobStatus::running || !shadow->events.from_start(out))
        out.push_back({EventKind::status, shadow->events.last_seq(), view});
      seq = shadow->events.last_seq();
    }
    if (is_finished(j->record.status)) {
      out.push_back({EventKind::done, seq + 1, std::move(view)});  // its own id, as alone
      watched_.erase(id);
      return false;
    }
    shadow->remote_ended = false;  // ended one run, not the job: it was queued again
  }
  keep_watching();
  return true;
}

void JobService::publish(const Job& job, std::uint64_t seq, EventKind kind, const json& data,
                         bool replay) {
  auto it = watchers_.find(job.record.id);
  if (it == watchers_.end()) return;  // no node streams it: nothing to send (the common case)
  const auto now = std::chrono::steady_clock::now();
  if (std::none_of(it->second.begin(), it->second.end(),
                   [&](const auto& node) { return node.second > now; }))
    return;
  {
    std::lock_guard lock(outbox_mu_);
    outbox_.push_back({job.record.id, job.token, seq, kind, data, replay, false});
  }
  cv_outbox_.notify_one();
}

void JobService::publish_end(const std::string& id, std::int64_t run) {
  if (!watchers_.count(id)) return;
  {
    std::lock_guard lock(outbox_mu_);
    outbox_.push_back({id, run, 0, EventKind::status, nullptr, false, true});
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
      cluster_->notify(kEventsChannel, payloads);
    } catch (const std::exception& e) {
      spdlog::debug("cluster: cannot relay {} event batch(es): {}", payloads.size(), e.what());
    }
  }
}

void JobService::watch_heard(const std::string& payload) {
  const auto space = payload.find(' ');
  if (space == std::string::npos) return;
  const std::string id = payload.substr(0, space), node = payload.substr(space + 1);
  if (node == cluster_->options().node_id) return;  // its own keepalive
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard lock(mu_);
  auto& until = watchers_[id][node];
  const bool fresh = until < now;
  until = now + kWatchExpiry;
  auto it = jobs_.find(id);
  // Not this node's job (yet: a claim relays it from its first event), or
  // relayed already.
  if (!fresh || it == jobs_.end()) return;
  // A new watcher: what the ring holds, then (queued after it, under the
  // same lock) the live events.
  std::vector<StreamEvent> held;
  it->second->events.held(held);
  for (const auto& e : held) publish(*it->second, e.seq.value_or(0), e.kind, e.data, true);
}

void JobService::relay(const std::string& payload) {
  const auto newline = payload.find('\n');
  if (newline == std::string::npos) return;
  const std::string id = payload.substr(0, newline);
  {
    std::lock_guard lock(mu_);
    if (!watched_.count(id)) return;  // nobody here follows it: not even parsed
  }
  json p = json::parse(payload.begin() + static_cast<std::ptrdiff_t>(newline) + 1, payload.end(),
                       nullptr, false);
  if (!p.is_object() || !p.contains("run") || !p["run"].is_number_integer()) return;
  const auto run = p["run"].get<std::int64_t>();
  auto flag = [&](const char* key) { return p.contains(key) && p[key] == true; };
  const bool replay = flag("replay");
  {
    std::lock_guard lock(mu_);
    auto it = watched_.find(id);
    if (it == watched_.end()) return;
    Job& shadow = *it->second.shadow;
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

JobService::JobPtr JobService::cluster_take_next(bool& point, IdleQueue& idle, bool express) {
  for (;;) {
    std::uint64_t epoch;
    {
      std::lock_guard lock(mu_);
      if (stop_workers_) return nullptr;
      epoch = work_epoch_;
      // No NOTIFY since this worker found the queue empty (every job queued
      // anywhere NOTIFYs): a sweep point goes next without a claim's round
      // trip, which cost more than a short point. Still asked every poll.
      if (!express && idle.epoch == epoch &&
          std::chrono::steady_clock::now() - idle.at < kClaimPoll && points_ &&
          points_->has_point()) {
        point = true;
        return nullptr;
      }
    }
    std::optional<Claimed> claimed;
    try {
      claimed = cluster_->claim(express ? options_.express_work : 0);
      if (!claimed) idle = {epoch, std::chrono::steady_clock::now()};
    } catch (const std::exception& e) {
      spdlog::warn("cluster: cannot claim a job: {}", e.what());
      std::unique_lock lock(mu_);
      cv_work_.wait_for(lock, std::chrono::seconds(1), [&] { return stop_workers_; });
      continue;
    }
    if (claimed) {
      auto job = std::make_shared<Job>();
      job->record = std::move(claimed->record);
      job->token = claimed->token;
      job->cancel = claimed->cancel_requested;
      try {
        job->spec = codec::parse_problem(json::parse(job->record.spec));
        job->live.iterations = job->spec->solver.iterations;
        job->work = estimated_work(*job->spec);
      } catch (const std::exception& e) {
        // Cannot happen with specs this version accepted; say so rather than loop.
        JobRecord r = job->record;
        r.status = JobStatus::failed;
        r.finished_ms = now_ms();
        r.error = JobError{JobErrorType::invalid_stored_spec, e.what(), {}};
        try {
          cluster_->finish(r, {}, job->token);
        } catch (const std::exception& write) {
          spdlog::error("job {}: cannot store its end: {}", r.id, write.what());
        }
        continue;
      }
      std::unique_lock lock(mu_);
      if (stop_workers_) {  // claimed as the node stops: back to the queue for another
        lock.unlock();
        try {
          cluster_->requeue(job->record.id, job->token);
        } catch (const std::exception&) {  // its lease runs out; a rescue re-queues it
        }
        return nullptr;
      }
      jobs_[job->record.id] = job;
      ++running_;
      json view = job->view();
      // Relayed at once to the nodes already watching it (heard while it was queued).
      publish(*job, job->events.push(EventKind::status, view), EventKind::status, view);
      lock.unlock();
      cv_events_.notify_all();
      return job;
    }
    std::unique_lock lock(mu_);
    if (!express && points_ && points_->has_point()) {
      point = true;
      return nullptr;
    }
    // A NOTIFY wakes this at once; the poll is for a notification missed
    // while the LISTEN connection was down.
    cv_work_.wait_for(lock, kClaimPoll, [&] {
      return stop_workers_ || work_epoch_ != epoch || (!express && points_ && points_->has_point());
    });
  }
}

void JobService::cluster_start() {
  cluster_->join();
  {
    std::lock_guard lock(mu_);
    accepting_ = true;
  }
  spdlog::info("cluster: node {} ({}, {} worker(s), lease {} s)", cluster_->options().node_id,
               cluster_->options().role, options_.workers, cluster_->options().lease_seconds);
  for (int i = 0; i < options_.workers; ++i)
    workers_.emplace_back([this] { worker_loop(/*express=*/false); });
  // As on one node: one more worker for short jobs only (a node of the API
  // role runs none).
  if (options_.workers > 0 && options_.express_work > 0)
    workers_.emplace_back([this] { worker_loop(/*express=*/true); });
  cluster_threads_.emplace_back([this] { heartbeat_loop(); });
  cluster_threads_.emplace_back([this] { listen_loop(); });  // wake-ups, cancels, others' events
  if (options_.workers > 0) cluster_threads_.emplace_back([this] { publish_loop(); });
}

void JobService::cluster_stop() {
  {
    std::lock_guard lock(mu_);
    stop_cluster_ = true;
  }
  cv_cluster_.notify_all();
  {
    std::lock_guard lock(outbox_mu_);
    stop_publish_ = true;
  }
  cv_outbox_.notify_all();
  for (auto& t : cluster_threads_) t.join();
  cluster_threads_.clear();
  cluster_->leave();
}

void JobService::heartbeat_loop() {
  using namespace std::chrono;
  const double lease = cluster_->options().lease_seconds;
  // Rescue soon after a lease expires (a lost node's jobs wait at most a
  // tick beyond their lease); renew at a third of the lease, so that two
  // missed heartbeats still leave the lease standing.
  const auto tick = milliseconds(std::clamp<long>(static_cast<long>(lease * 250), 100, 1000));
  const auto renew_every = milliseconds(static_cast<long>(lease * 1000 / 3));
  auto last_renew = steady_clock::now(), last_retention = steady_clock::time_point{};
  for (;;) {
    {
      std::unique_lock lock(mu_);
      if (cv_cluster_.wait_for(lock, tick, [&] { return stop_cluster_; })) return;
    }
    const auto now = steady_clock::now();
    if (now - last_renew >= renew_every) {
      last_renew = now;
      // The runs before the heartbeat: a run claimed meanwhile is not in its answer.
      struct Run {
        JobPtr job;
        std::string id;
        std::int64_t token;
      };
      std::vector<Run> before;
      {
        std::lock_guard lock(mu_);
        for (const auto& [id, job] : jobs_) before.push_back({job, id, job->token});
      }
      try {
        std::vector<std::int64_t> tokens;
        for (const auto& run : before) tokens.push_back(run.token);
        const auto chunk_tokens = points_ ? points_->lease_tokens() : std::vector<std::int64_t>{};
        auto beat = cluster_->heartbeat(tokens, chunk_tokens);
        if (points_) points_->leases_renewed(chunk_tokens, beat.chunks);
        std::map<std::string, const Held*> by_id;
        for (const auto& h : beat.runs) by_id[h.id] = &h;
        for (auto& [job, id, token] : before) {
          if (job->ending) continue;  // ended meanwhile: not running, not lost
          auto it = by_id.find(id);
          if (it == by_id.end() || it->second->token != token) {
            if (!job->lost.exchange(true))
              spdlog::warn(
                  "job {}: this node's lease was lost (rescued by another node); "
                  "stopping its run, which writes nothing",
                  id);
          } else if (it->second->cancel_requested) {
            job->cancel = true;  // a cancel whose NOTIFY was missed
          }
        }
      } catch (const std::exception& e) {
        spdlog::warn("cluster: heartbeat failed: {}", e.what());
      }
    }
    {
      // Watches no stream asked about for a while: their streams are gone.
      std::lock_guard lock(mu_);
      std::erase_if(watched_, [&](const auto& kv) { return now - kv.second.used > seconds(30); });
      // Other nodes' watches whose keepalives stopped: their streams are gone.
      for (auto it = watchers_.begin(); it != watchers_.end();) {
        std::erase_if(it->second, [&](const auto& node) { return node.second < now; });
        it = it->second.empty() ? watchers_.erase(it) : std::next(it);
      }
    }
    // Retention every few seconds; the rescue every tick.
    RetentionPolicy retention;
    if (now - last_retention >= seconds(5)) {
      last_retention = now;
      retention = options_.retention;
    }
    try {
      auto done = cluster_->housekeeping(retention);
      for (const auto& id : done.requeued)
        spdlog::warn("job {} re-queued: its node's lease expired", id);
      for (const auto& id : done.failed)
        spdlog::warn("job {} failed as lost: its node's lease expired on its last attempt", id);
      if (!done.pruned.empty())
        spdlog::info("retention: pruned {} finished job(s)", done.pruned.size());
      if (done.chunks_requeued > 0)
        spdlog::warn("{} sweep chunk(s) re-queued: their node's lease expired",
                     done.chunks_requeued);
      if (!done.pruned_sweeps.empty())
        spdlog::info("retention: pruned {} finished sweep(s)", done.pruned_sweeps.size());
    } catch (const std::exception& e) {
      spdlog::warn("cluster: housekeeping failed: {}", e.what());
    }
  }
}

void JobService::listen_loop() {
  const Cluster::Notified on = [this](const std::string& channel, const std::string& payload) {
    if (points_) points_->notified(channel, payload);  // before the workers wake
    if (channel == kWorkChannel) {
      {
        std::lock_guard lock(mu_);
        ++work_epoch_;
      }
      cv_work_.notify_all();
    } else if (channel == kCancelChannel) {
      std::lock_guard lock(mu_);
      if (auto it = jobs_.find(payload); it != jobs_.end()) it->second->cancel = true;
    } else if (channel == kEventsChannel) {
      relay(payload);
    } else if (channel == kWatchChannel) {
      watch_heard(payload);
    }
  };
  for (;;) {
    {
      std::lock_guard lock(mu_);
      if (stop_cluster_) return;
    }
    cluster_->listen(std::chrono::milliseconds(500), on);
  }
}

}  // namespace otoc::server
