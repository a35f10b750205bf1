#include "local_engine.hpp"

#include <spdlog/spdlog.h>

#include "idempotency.hpp"
#include "ids.hpp"
#include "janitor.hpp"

namespace otoc::server {

namespace {

// Why a job, or a sweep chunk's point, failed as lost on one node: the
// server stopped (killed, crashed, restarted) during each of its runs.
std::string lost_on_restart(const char* doing, int max_attempts) {
  return std::string("the server stopped while ") + doing + " on each of its " +
         std::to_string(max_attempts) + " attempt(s) (--max-attempts)";
}

enum class ChunkState : std::uint8_t { queued, running, done, cancelled };

// Newest first: the id-ordered `map` of jobs or sweeps walked backwards from
// just below `cursor`, at most `limit` of `statuses` (any when empty).
template <typename Map, typename View>
auto newest_first(const Map& map, const std::set<JobStatus>& statuses, std::size_t limit,
                  const std::string& cursor, View view) {
  std::vector<decltype(view(map.begin()->second))> out;
  for (auto it = cursor.empty() ? map.end() : map.lower_bound(cursor);
       it != map.begin() && out.size() < limit;) {
    --it;
    if (statuses.empty() || statuses.count(it->second.record.status))
      out.push_back(view(it->second));
  }
  return out;
}

// A job or sweep gone from `map`, and its Idempotency-Key with it.
template <typename Map>
void erase(Map& map, typename Map::iterator it, IdempotencyKeys& keys) {
  if (!it->second.record.idempotency_key.empty()) keys.forget(it->second.record.idempotency_key);
  map.erase(it);
}

// The ids of `map` that `policy` prunes of those `finished`, erased.
template <typename Map, typename Finished>
std::vector<std::string> prune_map(Map& map, IdempotencyKeys& keys, const RetentionPolicy& policy,
                                   Finished finished) {
  std::vector<FinishedJob> done;
  for (auto it = map.rbegin(); it != map.rend(); ++it)  // newest first
    if (finished(it->second.record)) done.push_back({it->first, it->second.record.finished_ms});
  auto ids = jobs_to_prune(done, policy, now_ms());
  for (const auto& id : ids) erase(map, map.find(id), keys);
  return ids;
}

class LocalEngine final : public Engine {
 public:
  LocalEngine(std::unique_ptr<Store> store, NodeOptions options)
      : store_(std::move(store)), options_(std::move(options)) {}
  ~LocalEngine() override { stop(); }

  const NodeOptions& node() const override { return options_; }
  const char* store_name() const override { return "sqlite"; }
  bool healthy() override { return store_->healthy(); }
  void relay(const std::string&, const std::vector<std::string>&) override {}

  void start() override;
  void stop() override {
    janitor_.stop();
    store_->close();  // its writer drains: every callback has run
  }
  std::vector<NodeRow> nodes() override;

  Admitted<JobRecord> insert_job(const JobRecord&) override;
  std::optional<EngineJob> job(const std::string& id) override;
  std::vector<EngineJob> jobs(const std::set<JobStatus>&, std::size_t limit,
                              const std::string& cursor) override;
  std::optional<StoredResult> result(const std::string& id) override { return store_->result(id); }
  std::size_t queued() override {
    std::lock_guard lock(mu_);
    return queue_.size();
  }
  std::optional<Claimed> claim(double max_work) override;
  bool finish(const JobRecord&, const StoredResult&, std::int64_t token) override;
  bool requeue(const std::string& id, std::int64_t token) override;
  Removal cancel_or_delete(const std::string& id, EngineJob& out) override;
  bool annotate(const std::string& id, const JobAnnotation&, EngineJob& out) override;

  Admitted<SweepRecord> insert_sweep(const SweepRecord&) override;
  std::optional<EngineSweep> sweep(const std::string& id) override;
  std::vector<EngineSweep> sweeps(const std::set<JobStatus>&, std::size_t limit,
                                  const std::string& cursor) override;
  std::map<JobStatus, std::size_t> sweep_counts() override;
  std::size_t queued_points() override;
  std::optional<PointRecord> sweep_point(const std::string& id, std::size_t index) override;
  std::vector<PointRecord> sweep_points(const std::string& id) override;
  std::optional<std::string> point_result(const std::string& id, std::size_t index) override {
    return store_->point_result(id, index);
  }
  std::int64_t point_bytes(const std::string& id) override { return store_->point_bytes(id); }
  std::optional<SweepChunk> claim_chunk() override;
  void write_chunk(const SweepChunk&, std::vector<ChunkPoint>, ChunkEnd, ChunkWritten) override;
  Removal cancel_or_delete_sweep(const std::string& id, EngineSweep& out) override;
  void forget(std::int64_t) override {}  // a lease of one node never runs out

 private:
  struct Job {
    JobRecord record;
    bool cancel_requested = false;
    std::int64_t token = 0;  // of the run, while it runs
  };
  struct Chunk {
    std::size_t lo = 0, hi = 0;
    ChunkState state = ChunkState::queued;
    std::int64_t token = 0;
    int attempts = 0;
  };
  struct Sweep {
    SweepRecord record;
    std::vector<PointRecord> points;  // by index; a point without a row has not finished
    std::vector<Chunk> chunks;
    std::size_t succeeded = 0, failed = 0;
    // A finished sweep's points are the store's alone (read when asked),
    // and its counts are read when first shown: a restart costs nothing
    // per stored point of a finished sweep.
    bool in_memory = true, counted = true;
  };

  EngineJob view(const Job& j) const {
    return {j.record, j.cancel_requested, j.token ? options_.node_id : ""};
  }
  static EngineSweep view(const Sweep& s) {
    EngineSweep out{s.record, s.succeeded, s.failed, 0};
    for (const auto& k : s.chunks) out.running += k.state == ChunkState::running;
    return out;
  }
  // Under mu_: the chunk of `claim`, if the claim still holds it.
  Chunk* held(const SweepChunk& claim, Sweep*& s);
  // Under mu_: the sweep's end once none of its chunks waits or runs.
  static std::optional<JobStatus> end_if_settled(Sweep&);
  void prune();  // retention, on the janitor's thread
  // The counts of those of `ids` not counted yet, read from the store.
  void count(const std::vector<std::string>& ids);

  std::unique_ptr<Store> store_;
  const NodeOptions options_;
  std::mutex mu_;
  std::map<std::string, Job> jobs_;      // by id = by creation time
  std::set<std::string> queue_;          // queued, oldest first
  std::size_t reserved_ = 0;             // places held by submissions being committed
  std::map<std::string, Sweep> sweeps_;  // by id
  IdempotencyKeys job_keys_, sweep_keys_;
  std::int64_t tokens_ = 0;
  std::int64_t started_ms_ = 0;
  Janitor janitor_{std::chrono::seconds(5), [this] { prune(); }};
};

void LocalEngine::start() {
  std::vector<JobRecord> restarted, lost;
  {
    std::lock_guard lock(mu_);
    for (auto& r : store_->load_all()) {
      // Its attempt was counted before it ran: a job running at each of
      // --max-attempts stops may be what stopped the server, so it fails
      // rather than take the server down again at every restart.
      if (r.status == JobStatus::running && r.attempts >= options_.max_attempts) {
        r.status = JobStatus::failed;
        r.finished_ms = now_ms();
        r.error =
            JobError{JobErrorType::lost, lost_on_restart("running it", options_.max_attempts), {}};
        lost.push_back(r);
      } else if (r.status == JobStatus::running) {
        restarted.push_back(r);
      }
      if (r.status == JobStatus::running || r.status == JobStatus::queued) {
        r.status = JobStatus::queued;
        r.started_ms = 0;
        queue_.insert(r.id);
      }
      if (!r.idempotency_key.empty()) job_keys_.restore(r.idempotency_key, r.id);
      const std::string id = r.id;  // r is moved from below, before the key is read
      jobs_[id] = Job{std::move(r)};
    }
  }
  for (const auto& r : lost) {
    store_->finish(r, {});
    spdlog::warn(
        "job {} failed as lost: the server stopped while running it on each of its {} "
        "attempt(s) (--max-attempts)",
        r.id, r.attempts);
  }
  for (const auto& r : restarted) {
    store_->requeue(r.id);
    spdlog::warn("job {} re-queued: it was running when the server stopped (attempt {} of {})",
                 r.id, r.attempts, options_.max_attempts);
  }
  if (!queue_.empty()) spdlog::info("{} job(s) queued from the store", queue_.size());
  // A sweep's chunks are not stored: a chunk without every point stored is
  // queued again.
  for (auto& rec : store_->load_sweeps()) {
    Sweep s;
    s.record = std::move(rec);
    if (s.record.finished_ms != 0) {
      s.in_memory = s.counted = false;
      if (!s.record.idempotency_key.empty())
        sweep_keys_.restore(s.record.idempotency_key, s.record.id);
      const std::string id = s.record.id;
      std::lock_guard lock(mu_);
      sweeps_[id] = std::move(s);
      continue;
    }
    s.points.resize(s.record.points);
    for (auto& p : store_->load_points(s.record.id)) {
      if (p.index >= s.points.size()) continue;
      ++(p.status == JobStatus::succeeded ? s.succeeded : s.failed);
      s.points[p.index] = std::move(p);
    }
    const bool open = s.record.finished_ms == 0;
    const auto attempts = open ? store_->chunk_attempts(s.record.id) : std::map<std::size_t, int>{};
    std::size_t left = 0;
    for (std::size_t lo = 0, n = chunk_points(s.points.size()); lo < s.points.size(); lo += n) {
      Chunk k{lo, std::min(lo + n, s.points.size())};
      if (auto a = attempts.find(lo); a != attempts.end()) k.attempts = a->second;
      std::size_t todo = 0;
      for (std::size_t i = k.lo; i < k.hi; ++i) todo += s.points[i].row.empty();
      k.state = !open || todo == 0                        ? ChunkState::done
                : s.record.status == JobStatus::cancelled ? ChunkState::cancelled
                                                          : ChunkState::queued;
      if (k.state == ChunkState::queued) left += todo;
      s.chunks.push_back(k);
    }
    if (open && end_if_settled(s)) {  // its last point was stored, its end was not
      store_->update_sweep(s.record);
    } else if (open) {
      spdlog::info("sweep {}: {} of {} point(s) still to run", s.record.id, left, s.record.points);
    }
    if (!s.record.idempotency_key.empty())
      sweep_keys_.restore(s.record.idempotency_key, s.record.id);
    const std::string id = s.record.id;
    std::lock_guard lock(mu_);
    sweeps_[id] = std::move(s);
  }
  started_ms_ = now_ms();
  tokens_ = started_ms_ << 16;  // a lease of before a restart never matches a new one
  janitor_.start();
  wake();
}

std::vector<NodeRow> LocalEngine::nodes() {
  std::lock_guard lock(mu_);
  NodeRow self{
      options_.node_id, options_.role, options_.workers, 0, started_ms_, now_ms(), 0, true};
  for (const auto& [id, j] : jobs_) self.running += j.token != 0;
  return {self};
}

Admitted<JobRecord> LocalEngine::insert_job(const JobRecord& r) {
  const std::string& key = r.idempotency_key;
  if (!key.empty())
    if (auto first = job_keys_.admit(key, r.id)) {
      std::lock_guard lock(mu_);
      auto it = jobs_.find(*first);
      if (it == jobs_.end()) throw key_first_failed();  // deleted meanwhile
      return {false, it->second.record};
    }
  {
    std::lock_guard lock(mu_);
    if (queue_.size() + reserved_ >= options_.queue_size) {
      if (!key.empty()) job_keys_.failed(key);
      return {true, std::nullopt};
    }
    ++reserved_;
  }
  try {
    store_->insert(r);  // durable before anyone hears of the id
  } catch (...) {
    std::lock_guard lock(mu_);
    --reserved_;
    if (!key.empty()) job_keys_.failed(key);
    throw;
  }
  {
    std::lock_guard lock(mu_);
    --reserved_;
    jobs_[r.id] = Job{r};
    queue_.insert(r.id);
  }
  if (!key.empty()) job_keys_.committed(key);
  wake();
  return {};
}

std::optional<EngineJob> LocalEngine::job(const std::string& id) {
  std::lock_guard lock(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return std::nullopt;
  return view(it->second);
}

std::vector<EngineJob> LocalEngine::jobs(const std::set<JobStatus>& statuses, std::size_t limit,
                                         const std::string& cursor) {
  std::lock_guard lock(mu_);
  return newest_first(jobs_, statuses, limit, cursor, [this](const Job& j) { return view(j); });
}

std::optional<Claimed> LocalEngine::claim(double max_work) {
  Claimed c;
  {
    std::lock_guard lock(mu_);
    auto q = queue_.begin();
    if (max_work > 0)  // the express lane: the oldest short job, never one of unknown work
      while (q != queue_.end() &&
             !(jobs_.at(*q).record.work > 0 && jobs_.at(*q).record.work <= max_work))
        ++q;
    if (q == queue_.end()) return std::nullopt;
    Job& j = jobs_.at(*q);
    queue_.erase(q);
    j.record.status = JobStatus::running;
    j.record.started_ms = now_ms();
    j.record.attempts += 1;
    j.token = ++tokens_;
    c = {j.record, j.token, j.cancel_requested};
  }
  try {
    store_->mark_running(c.record.id, c.record.started_ms);
  } catch (const std::exception& e) {
    spdlog::error("job {}: cannot record start: {}", c.record.id, e.what());
  }
  return c;
}

bool LocalEngine::finish(const JobRecord& r, const StoredResult& result, std::int64_t token) {
  {
    std::lock_guard lock(mu_);
    auto it = jobs_.find(r.id);
    if (it == jobs_.end() || it->second.token != token) return false;
  }
  store_->finish(r, result);
  {
    std::lock_guard lock(mu_);
    Job& j = jobs_.at(r.id);
    // A run knows nothing of an annotation written while it ran.
    JobAnnotation annotation = std::move(j.record.annotation);
    j.record = r;
    j.record.annotation = std::move(annotation);
    j.token = 0;
    j.cancel_requested = false;
  }
  janitor_.nudge();
  return true;
}

bool LocalEngine::requeue(const std::string& id, std::int64_t token) {
  {
    std::lock_guard lock(mu_);
    auto it = jobs_.find(id);
    if (it == jobs_.end() || it->second.token != token) return false;
  }
  store_->requeue(id);
  {
    std::lock_guard lock(mu_);
    Job& j = jobs_.at(id);
    j.record.status = JobStatus::queued;
    j.record.started_ms = 0;
    j.token = 0;
    queue_.insert(id);
  }
  wake();
  return true;
}

bool LocalEngine::annotate(const std::string& id, const JobAnnotation& a, EngineJob& out) {
  {
    std::lock_guard lock(mu_);
    if (!jobs_.count(id)) return false;
  }
  store_->annotate(id, a);
  std::lock_guard lock(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return false;  // deleted meanwhile
  it->second.record.annotation = a;
  out = view(it->second);
  return true;
}

Removal LocalEngine::cancel_or_delete(const std::string& id, EngineJob& out) {
  std::unique_lock lock(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return Removal::missing;
  Job& j = it->second;
  if (j.record.status == JobStatus::running) {
    j.cancel_requested = true;  // this node's run hears of it from the service
    out = view(j);
    return Removal::cancelling;
  }
  if (j.record.status == JobStatus::queued) {
    j.record.status = JobStatus::cancelled;
    j.record.finished_ms = now_ms();
    queue_.erase(id);
    out = view(j);
    lock.unlock();
    store_->finish(out.record, {});
    return Removal::cancelled;
  }
  erase(jobs_, it, job_keys_);
  lock.unlock();
  store_->remove({id});
  return Removal::deleted;
}

Admitted<SweepRecord> LocalEngine::insert_sweep(const SweepRecord& r) {
  const std::string& key = r.idempotency_key;
  if (!key.empty())
    if (auto first = sweep_keys_.admit(key, r.id)) {
      std::lock_guard lock(mu_);
      auto it = sweeps_.find(*first);
      if (it == sweeps_.end()) throw key_first_failed();  // deleted meanwhile
      return {false, it->second.record};
    }
  if (options_.max_queued_points > 0 && queued_points() + r.points > options_.max_queued_points) {
    if (!key.empty()) sweep_keys_.failed(key);
    return {true, std::nullopt};
  }
  try {
    store_->insert_sweep(r);
  } catch (...) {
    if (!key.empty()) sweep_keys_.failed(key);
    throw;
  }
  Sweep s{r, std::vector<PointRecord>(r.points), {}};
  for (std::size_t lo = 0, n = chunk_points(r.points); lo < r.points; lo += n)
    s.chunks.push_back({lo, std::min(lo + n, r.points)});
  {
    std::lock_guard lock(mu_);
    sweeps_[r.id] = std::move(s);
  }
  if (!key.empty()) sweep_keys_.committed(key);
  wake();
  return {};
}

void LocalEngine::count(const std::vector<std::string>& ids) {
  for (const auto& id : ids) {
    {
      std::lock_guard lock(mu_);
      auto it = sweeps_.find(id);
      if (it == sweeps_.end() || it->second.counted) continue;
    }
    const auto [succeeded, failed] = store_->point_counts(id);
    std::lock_guard lock(mu_);
    if (auto it = sweeps_.find(id); it != sweeps_.end() && !it->second.counted) {
      it->second.succeeded = succeeded;
      it->second.failed = failed;
      it->second.counted = true;
    }
  }
}

std::optional<EngineSweep> LocalEngine::sweep(const std::string& id) {
  count({id});
  std::lock_guard lock(mu_);
  auto it = sweeps_.find(id);
  if (it == sweeps_.end()) return std::nullopt;
  return view(it->second);
}

std::vector<EngineSweep> LocalEngine::sweeps(const std::set<JobStatus>& statuses, std::size_t limit,
                                             const std::string& cursor) {
  auto page = [&] {
    return newest_first(sweeps_, statuses, limit, cursor, [](const Sweep& s) { return view(s); });
  };
  std::vector<std::string> uncounted;
  {
    std::lock_guard lock(mu_);
    for (const auto& s : page())
      if (!sweeps_.at(s.record.id).counted) uncounted.push_back(s.record.id);
  }
  count(uncounted);
  std::lock_guard lock(mu_);
  return page();
}

std::map<JobStatus, std::size_t> LocalEngine::sweep_counts() {
  std::lock_guard lock(mu_);
  std::map<JobStatus, std::size_t> out;
  for (auto s : kJobStatuses) out[s] = 0;
  for (const auto& [id, s] : sweeps_) ++out[s.record.status];
  return out;
}

std::size_t LocalEngine::queued_points() {
  std::lock_guard lock(mu_);
  std::size_t n = 0;
  for (const auto& [id, s] : sweeps_)
    for (const auto& k : s.chunks) n += k.state == ChunkState::queued ? k.hi - k.lo : 0;
  return n;
}

std::optional<PointRecord> LocalEngine::sweep_point(const std::string& id, std::size_t index) {
  {
    std::lock_guard lock(mu_);
    auto it = sweeps_.find(id);
    if (it == sweeps_.end() || index >= it->second.record.points) return std::nullopt;
    if (it->second.in_memory) {
      if (it->second.points[index].row.empty()) return std::nullopt;
      return it->second.points[index];
    }
  }
  return store_->load_point(id, index);  // stored before it showed
}

std::vector<PointRecord> LocalEngine::sweep_points(const std::string& id) {
  {
    std::lock_guard lock(mu_);
    std::vector<PointRecord> out;
    auto it = sweeps_.find(id);
    if (it == sweeps_.end()) return out;
    if (it->second.in_memory) {
      for (const auto& p : it->second.points)
        if (!p.row.empty()) out.push_back(p);
      return out;
    }
  }
  return store_->load_points(id);
}

std::optional<SweepChunk> LocalEngine::claim_chunk() {
  std::optional<SweepRecord> started;
  SweepChunk out;
  {
    std::lock_guard lock(mu_);
    Sweep* s = nullptr;
    Chunk* k = nullptr;
    for (auto& [id, sweep] : sweeps_) {  // the oldest sweep's first queued chunk
      for (auto& chunk : sweep.chunks)
        if (chunk.state == ChunkState::queued) {
          k = &chunk;
          break;
        }
      if (k) {
        s = &sweep;
        break;
      }
    }
    if (!k) return std::nullopt;
    k->state = ChunkState::running;
    k->token = ++tokens_;
    ++k->attempts;
    out = {s->record.id, k->lo, k->hi, k->token, {}, s->record.status == JobStatus::cancelled,
           k->attempts,  {}};
    for (std::size_t i = k->lo; i < k->hi; ++i)
      if (s->points[i].row.empty()) out.todo.push_back(i);
    if (s->record.status == JobStatus::queued) {
      s->record.status = JobStatus::running;
      s->record.started_ms = now_ms();
      started = s->record;
    }
  }
  if (started) store_->update_sweep(*started, [](std::exception_ptr) {});
  // Durable before its points run, as a job's attempt is (claim()).
  try {
    store_->claim_chunk(out.sweep_id, out.lo);
  } catch (const std::exception& e) {
    spdlog::error("sweep {}: cannot record the claim of points {}-{}: {}", out.sweep_id, out.lo,
                  out.hi - 1, e.what());
  }
  if (out.attempts > options_.max_attempts)
    out.lost_error = "lost: " + lost_on_restart("solving this point", options_.max_attempts);
  return out;
}

std::optional<JobStatus> LocalEngine::end_if_settled(Sweep& s) {
  if (s.record.finished_ms != 0) return std::nullopt;
  for (const auto& k : s.chunks)
    if (k.state == ChunkState::queued || k.state == ChunkState::running) return std::nullopt;
  if (s.record.status != JobStatus::cancelled)
    s.record.status = s.succeeded ? JobStatus::succeeded : JobStatus::failed;
  s.record.finished_ms = now_ms();
  return s.record.status;
}

LocalEngine::Chunk* LocalEngine::held(const SweepChunk& claim, Sweep*& s) {
  auto it = sweeps_.find(claim.sweep_id);
  if (it == sweeps_.end()) return nullptr;
  s = &it->second;
  for (auto& k : s->chunks)
    if (k.lo == claim.lo)
      return k.token == claim.token && k.state == ChunkState::running ? &k : nullptr;
  return nullptr;
}

void LocalEngine::write_chunk(const SweepChunk& claim, std::vector<ChunkPoint> points, ChunkEnd end,
                              ChunkWritten done) {
  {
    std::lock_guard lock(mu_);
    Sweep* s = nullptr;
    if (!held(claim, s)) return done({});
  }
  // The points show, and the chunk moves on, once they are durable: a point
  // a client has seen is never lost.
  store_->insert_points(
      claim.sweep_id, points, [this, claim, points, end, done](std::exception_ptr err) mutable {
        ChunkWrite w;
        bool released = false;
        std::optional<SweepRecord> ended;
        {
          std::lock_guard lock(mu_);
          Sweep* s = nullptr;
          Chunk* k = held(claim, s);
          if (!k) return done({});
          if (err) {  // not stored: solved again, from the chunk queued again
            spdlog::error("sweep {}: cannot store points {}-{}", claim.sweep_id, claim.lo,
                          claim.hi - 1);
            k->state = ChunkState::queued;
            --k->attempts;
            store_->release_chunk(claim.sweep_id, claim.lo);
            released = true;
          } else {
            w.held = true;
            for (auto& p : points) {
              PointRecord& slot = s->points[p.point.index];
              if (!slot.row.empty()) continue;
              ++(p.point.status == JobStatus::succeeded ? s->succeeded : s->failed);
              slot = std::move(p.point);
            }
            w.cancel_requested = s->record.status == JobStatus::cancelled;
            if (end != ChunkEnd::none) {
              bool complete = true;
              for (std::size_t i = k->lo; i < k->hi; ++i) complete &= !s->points[i].row.empty();
              // A release is not an attempt (a node shutting down hands its chunk back).
              k->state = complete             ? ChunkState::done
                         : w.cancel_requested ? ChunkState::cancelled
                                              : ChunkState::queued;
              released = k->state == ChunkState::queued;
              if (released) {
                --k->attempts;
                store_->release_chunk(claim.sweep_id, claim.lo);
              }
              if ((w.ended = end_if_settled(*s))) {
                ended = s->record;
                // Every point is stored: the store answers for them now.
                s->in_memory = false;
                std::vector<PointRecord>().swap(s->points);
              }
            }
          }
        }
        if (ended) {
          store_->update_sweep(*ended, [](std::exception_ptr) {});
          janitor_.nudge();
        }
        if (released) wake();
        done(w);
      });
}

Removal LocalEngine::cancel_or_delete_sweep(const std::string& id, EngineSweep& out) {
  std::unique_lock lock(mu_);
  auto it = sweeps_.find(id);
  if (it == sweeps_.end()) return Removal::missing;
  Sweep& s = it->second;
  if (s.record.finished_ms != 0) {
    erase(sweeps_, it, sweep_keys_);
    lock.unlock();
    store_->remove_sweep(id);
    return Removal::deleted;
  }
  for (auto& k : s.chunks)
    if (k.state == ChunkState::queued) k.state = ChunkState::cancelled;
  s.record.status = JobStatus::cancelled;
  const bool ended = end_if_settled(s).has_value();
  out = view(s);
  lock.unlock();
  store_->update_sweep(out.record);
  if (ended) janitor_.nudge();
  return Removal::cancelled;
}

void LocalEngine::prune() {
  const RetentionPolicy& policy = options_.retention;
  if (!policy.enabled()) return;
  std::vector<std::string> jobs, sweeps;
  {
    std::lock_guard lock(mu_);
    jobs = prune_map(jobs_, job_keys_, policy,
                     [](const JobRecord& r) { return is_finished(r.status); });
    sweeps = prune_map(sweeps_, sweep_keys_, policy,
                       [](const SweepRecord& r) { return r.finished_ms != 0; });
  }
  try {
    if (!jobs.empty()) {
      store_->remove(jobs);
      spdlog::info("retention: pruned {} finished job(s)", jobs.size());
    }
    for (const auto& id : sweeps) store_->remove_sweep(id);
    if (!sweeps.empty()) spdlog::info("retention: pruned {} finished sweep(s)", sweeps.size());
  } catch (const std::exception& e) {
    spdlog::error("retention: cannot prune: {}", e.what());
  }
}

}  // namespace

std::unique_ptr<Engine> open_local_engine(std::unique_ptr<Store> store, NodeOptions options) {
  return std::make_unique<LocalEngine>(std::move(store), std::move(options));
}

}  // namespace otoc::server
