// The sweep service on many nodes sharing one PostgreSQL database
// (cluster.hpp, pg_sweeps.hpp). The database holds every sweep, its chunks
// and its points, and answers every read, so a sweep looks the same from
// any node. An idle worker takes a point of a chunk its node holds, or
// claims the next queued chunk; the node's workers share its chunks one
// point at a time (jobs still go first between points). The solved points
// of a chunk are written in one transaction fenced by the chunk's lease,
// at the chunk's end and at most every kWriteEvery before it, so a point
// costs its row and a share of a commit; the chunk's last write ends the
// sweep when it was the last chunk. A cancel on any node reaches the
// others' chunks through kCancelChannel, and any write of the chunk
// reports it too (a NOTIFY is a best effort).
#include <algorithm>

#include <spdlog/spdlog.h>

#include "api_paths.hpp"
#include "errors.hpp"
#include "ids.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/solver.hpp"
#include "run_solve.hpp"
#include "sweeps.hpp"

namespace otoc::server {

using nlohmann::json;

namespace {

using Clock = std::chrono::steady_clock;

// About 40 chunks a sweep (at most 100 points each): a 200-point sweep
// spreads over many workers on many nodes in chunks of 5, while a big one
// costs one claim and one write per 100 points.
std::size_t chunk_points(std::size_t points) {
  return std::clamp<std::size_t>((points + 39) / 40, 1, 100);
}

// Points of a chunk not yet written wait at most this long: the table and
// the progress of a sweep of slow points fill in, and a lost lease shows.
constexpr auto kWriteEvery = std::chrono::seconds(1);

// A claim found nothing: the workers ask again after this even without a NOTIFY.
constexpr auto kClaimPoll = std::chrono::milliseconds(1500);

}  // namespace

struct SweepService::Chunk {
  SweepChunk claim;
  std::shared_ptr<const codec::Sweep> sweep;
  std::size_t next = 0;     // claim.todo[next]: the next point to take
  std::size_t running = 0;  // points being solved
  std::vector<ChunkPoint> unwritten;
  std::atomic<bool> cancel{false}, lost{false};  // read by its running points' solves
  bool ended = false;
  Clock::time_point written = Clock::now();
  std::mutex write_mu;  // one write of the chunk at a time, in order

  bool taking() const { return !cancel && !lost && next < claim.todo.size(); }
};

ClusterSweep SweepService::cluster_find(const std::string& id) const {
  auto s = cluster_->sweep(id);
  if (!s) throw not_found("no sweep with id '" + id + "'");
  return std::move(*s);
}

std::shared_ptr<const codec::Sweep> SweepService::document(const SweepRecord& r) const {
  {
    std::lock_guard lock(mu_);
    if (auto it = documents_.find(r.id); it != documents_.end()) return it->second;
  }
  auto parsed = std::make_shared<const codec::Sweep>(codec::parse_sweep(json::parse(r.document)));
  std::lock_guard lock(mu_);
  if (documents_.size() >= 64) documents_.clear();  // a cache, not a registry
  return documents_.emplace(r.id, std::move(parsed)).first->second;
}

json SweepService::cluster_view(const ClusterSweep& s, bool detail) const {
  const SweepRecord& r = s.record;
  Counts n;
  n.succeeded = s.succeeded;
  n.failed = s.failed;
  const std::size_t left = r.points - std::min(r.points, s.succeeded + s.failed);
  // A claimed chunk solves a point at a time on each worker of its node.
  n.running = r.finished_ms ? 0 : std::min(left, s.running);
  (r.status == JobStatus::cancelled ? n.cancelled : n.queued) = left - n.running;
  std::optional<double> rate;
  if (r.started_ms && s.succeeded + s.failed > 0) {
    const double seconds = double((r.finished_ms ? r.finished_ms : now_ms()) - r.started_ms) / 1000;
    if (seconds > 0) rate = double(s.succeeded + s.failed) / seconds;
  }
  return view_of(r, *document(r), n, rate, detail);
}

SweepSubmission SweepService::cluster_submit(const std::string& canonical, codec::Sweep sweep,
                                             const std::string& key) {
  auto replay = [&](const ClusterSweep& earlier) -> SweepSubmission {
    if (earlier.record.request != canonical) throw key_reused(key, "sweep", earlier.record.id);
    return {cluster_view(earlier, true), earlier.record.id, true};
  };
  // The key's unique constraint decides across nodes; a read first spares
  // the common replay a failed insert.
  if (!key.empty())
    if (auto earlier = cluster_->sweep_by_key(key)) return replay(*earlier);
  ClusterSweep s;
  SweepRecord& r = s.record;
  r.id = new_job_id();
  r.request = canonical;
  r.document = dump(codec::to_json(sweep));
  r.idempotency_key = key;
  r.created_ms = now_ms();
  r.points = sweep.points();
  try {
    cluster_->insert_sweep(r, chunk_points(r.points));  // NOTIFYs every node's workers
  } catch (const StoreUnavailable&) {
    throw;
  } catch (const StoreError&) {
    if (key.empty()) throw;
    if (auto earlier = cluster_->sweep_by_key(key)) return replay(*earlier);
    throw key_first_failed();
  }
  {
    std::lock_guard lock(mu_);
    documents_[r.id] = std::make_shared<const codec::Sweep>(std::move(sweep));
    chunks_queued_ = true;
  }
  metrics_.sweep_submitted();
  spdlog::info("sweep {} queued: {} point(s) in chunks of {}", r.id, r.points,
               chunk_points(r.points));
  jobs_.wake_workers();
  return {cluster_view(s, true), r.id, false};
}

json SweepService::cluster_list(const std::set<JobStatus>& statuses, std::size_t limit,
                                const std::string& cursor) const {
  auto rows = cluster_->sweeps(statuses, limit + 1, cursor);
  json items = json::array();
  json next = nullptr;
  for (const auto& s : rows) {
    if (items.size() == limit) {
      next = items.back()["id"];
      break;
    }
    items.push_back(cluster_view(s, false));
  }
  return {{"sweeps", std::move(items)}, {"next_cursor", std::move(next)}};
}

json SweepService::cluster_point(const std::string& id, std::size_t index) const {
  const ClusterSweep s = cluster_find(id);
  if (index >= s.record.points)
    throw not_found("sweep " + id + " has no point " + std::to_string(index) + " (it has " +
                    std::to_string(s.record.points) + ")");
  const auto stored = cluster_->sweep_point(id, index);
  const char* status = stored                                    ? name(stored->status)
                       : s.record.status == JobStatus::cancelled ? "cancelled"
                                                                 : "queued";
  const std::string self = api_path("/sweeps/") + id + "/points/" + std::to_string(index);
  return {{"index", index},
          {"status", status},
          {"spec", document(s.record)->point_spec(index)},
          {"summary", stored ? json::parse(stored->row) : json(nullptr)},
          {"links",
           {{"self", self}, {"result", self + "/result"}, {"sweep", api_path("/sweeps/") + id}}}};
}

std::string SweepService::cluster_point_result(const std::string& id, std::size_t index) const {
  const ClusterSweep s = cluster_find(id);
  if (index >= s.record.points)
    throw not_found("sweep " + id + " has no point " + std::to_string(index));
  const auto stored = cluster_->sweep_point(id, index);
  if (!stored) throw conflict("point " + std::to_string(index) + " has not finished");
  if (stored->status != JobStatus::succeeded)
    throw conflict("point " + std::to_string(index) + " failed: it has no result");
  if (auto full = store_.point_result(id, index)) return *full;
  // keep = summary: the same spec solves to the same result, bit for bit.
  const ProblemSpec spec = codec::parse_problem(document(s.record)->point_spec(index));
  return dump(codec::to_json(solve(spec)));
}

std::pair<SweepRemoval, json> SweepService::cluster_cancel_or_delete(const std::string& id) {
  ClusterSweep after;
  switch (cluster_->cancel_or_delete_sweep(id, after)) {
    case ClusterRemoval::missing: throw not_found("no sweep with id '" + id + "'");
    case ClusterRemoval::deleted:
      spdlog::info("sweep {} deleted", id);
      return {SweepRemoval::deleted, nullptr};
    default: break;
  }
  notified(kCancelChannel, id);  // this node's chunks stop now, before the NOTIFY comes back
  cv_finished_.notify_all();
  spdlog::info("sweep {} cancelled", id);
  return {SweepRemoval::cancelled, cluster_view(after, true)};
}

void SweepService::notified(const std::string& channel, const std::string& payload) {
  std::lock_guard lock(mu_);
  if (channel == kWorkChannel) {
    chunks_queued_ = true;
    ++work_notices_;
  } else if (channel == kCancelChannel) {
    for (auto& k : chunks_)
      if (k->claim.sweep_id == payload) k->cancel = true;
  }
}

std::vector<std::int64_t> SweepService::lease_tokens() {
  std::lock_guard lock(mu_);
  std::vector<std::int64_t> out;
  // A lost chunk's lease is left to run out (another node has it, or this
  // one cannot solve it).
  for (const auto& k : chunks_)
    if (!k->lost) out.push_back(k->claim.token);
  return out;
}

void SweepService::leases_renewed(const std::vector<std::int64_t>& sent,
                                  const std::vector<std::int64_t>& held) {
  const std::set<std::int64_t> renewed(held.begin(), held.end());
  const std::set<std::int64_t> asked(sent.begin(), sent.end());
  std::lock_guard lock(mu_);
  for (const auto& k : chunks_)
    if (!k->ended && asked.count(k->claim.token) && !renewed.count(k->claim.token) &&
        !k->lost.exchange(true))
      spdlog::warn("sweep {}: this node's lease on points {}-{} was lost; its points stop",
                   k->claim.sweep_id, k->claim.lo, k->claim.hi - 1);
}

bool SweepService::cluster_has_point() const {
  for (const auto& k : chunks_)
    if (k->taking()) return true;
  return chunks_queued_ || Clock::now() - found_none_ >= kClaimPoll;
}

SweepService::ChunkPtr SweepService::claim_chunk() {
  std::uint64_t notices;
  {
    std::lock_guard lock(mu_);
    notices = work_notices_;
  }
  std::optional<SweepChunk> got;
  try {
    got = cluster_->claim_chunk();
  } catch (const std::exception& e) {
    spdlog::warn("cluster: cannot claim a sweep chunk: {}", e.what());
  }
  if (!got) {
    std::lock_guard lock(mu_);
    found_none_ = Clock::now();
    if (work_notices_ == notices) chunks_queued_ = false;  // unless a NOTIFY came meanwhile
    return nullptr;
  }
  auto k = std::make_shared<Chunk>();
  k->claim = std::move(*got);
  k->cancel = k->claim.cancel_requested;
  try {
    k->sweep = document(cluster_find(k->claim.sweep_id).record);
  } catch (const std::exception& e) {
    // Deleted meanwhile, or unreadable: its lease runs out.
    spdlog::warn("sweep {}: cannot solve its chunk: {}", k->claim.sweep_id, e.what());
    k->lost = true;
  }
  if (!k->claim.lost_error.empty())
    spdlog::warn("sweep {}: points {}-{} were claimed {} times; the {} without a row fail as lost",
                 k->claim.sweep_id, k->claim.lo, k->claim.hi - 1, k->claim.attempts,
                 k->claim.todo.size());
  std::lock_guard lock(mu_);
  chunks_.push_back(k);
  return k;
}

bool SweepService::cluster_run_point(const std::atomic<bool>& preempt) {
  ChunkPtr k;
  {
    std::lock_guard lock(mu_);
    for (const auto& c : chunks_)  // the oldest chunk first
      if (c->taking()) {
        k = c;
        break;
      }
  }
  if (!k && !(k = claim_chunk())) return false;
  std::optional<std::size_t> index;
  {
    std::lock_guard lock(mu_);
    if (k->taking()) {
      index = k->claim.todo[k->next++];
      ++k->running;
    }
  }
  if (index) {
    PointOutcome outcome = PointEnd{};
    if (!k->claim.lost_error.empty()) {
      // Not solved again: it may be what stopped the nodes before.
      std::get<PointEnd>(outcome).row =
          codec::point_row(*k->sweep, *index, {std::nullopt, k->claim.lost_error});
    } else {
      // As a job's run: a cancel, a lost lease (another node solves it) and
      // shutdown stop it; without a row it is solved again by whoever holds
      // the chunk next (the destructor releases the chunks held here).
      const auto t0 = Clock::now();
      outcome = otoc::server::run_point(*k->sweep, *index,
                                        with_deadline(
                                            [&] {
                                              if (k->cancel) return StopRequest::cancel;
                                              return preempt || k->lost ? StopRequest::preempt
                                                                        : StopRequest::none;
                                            },
                                            limits_.point_timeout),
                                        limits_.point_timeout, limits_.budget.solve_threads);
      if (std::holds_alternative<PointEnd>(outcome))
        metrics_.point_finished(std::chrono::duration<double>(Clock::now() - t0).count());
      else
        spdlog::log(k->lost ? spdlog::level::warn : spdlog::level::info,
                    "sweep {} point {} stopped after {:.3f} s ({})", k->claim.sweep_id, *index,
                    std::chrono::duration<double>(Clock::now() - t0).count(),
                    std::holds_alternative<Cancelled>(outcome) ? "cancelled"
                    : k->lost                                  ? "its chunk's lease was lost"
                                                               : "shutting down");
    }
    std::lock_guard lock(mu_);
    if (auto* solved = std::get_if<PointEnd>(&outcome))
      k->unwritten.push_back(
          {{*index, solved->ok ? JobStatus::succeeded : JobStatus::failed, dump(solved->row)},
           std::move(solved->result)});
    --k->running;
    if (std::holds_alternative<Preempted>(outcome) && !k->lost) return true;  // released later
  }
  write(k);
  return true;
}

void SweepService::write(const ChunkPtr& k, ChunkEnd when_over) {
  std::lock_guard order(k->write_mu);
  std::vector<ChunkPoint> points;
  ChunkEnd end = ChunkEnd::none;
  {
    std::lock_guard lock(mu_);
    if (k->ended) return;
    const bool over = when_over == ChunkEnd::release || (!k->taking() && k->running == 0);
    if (!over && Clock::now() - k->written < kWriteEvery) return;
    if (over) {
      end = when_over;
      k->ended = true;
    }
    points.swap(k->unwritten);
    k->written = Clock::now();
    if (k->lost) points.clear();  // another node has the chunk now
  }
  ChunkWrite w;
  if (!k->lost) {
    try {
      w = cluster_->write_chunk(k->claim, points, end);
    } catch (const std::exception& e) {
      // Its lease runs out and another node solves the points again.
      spdlog::error("sweep {}: cannot store points {}-{}: {}", k->claim.sweep_id, k->claim.lo,
                    k->claim.hi - 1, e.what());
    }
    if (!w.held)
      spdlog::warn("sweep {}: this node's lease on points {}-{} was lost; {} point(s) discarded",
                   k->claim.sweep_id, k->claim.lo, k->claim.hi - 1, points.size());
  }
  {
    std::lock_guard lock(mu_);
    if (!w.held) k->lost = true;
    if (w.cancel_requested) k->cancel = true;
    if (k->ended) std::erase(chunks_, k);
  }
  if (w.ended) {
    spdlog::info("sweep {} {}", k->claim.sweep_id, name(*w.ended));
    cv_finished_.notify_all();
  }
}

}  // namespace otoc::server
