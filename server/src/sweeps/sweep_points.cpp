// The sweep service as a work source. An idle worker takes a point of a
// chunk this node holds, or claims the next queued chunk from the engine;
// the node's workers share its chunks one point at a time (jobs still go
// first between points). The solved points of a chunk are written in one
// write fenced by the chunk's lease, at the chunk's end and at most every
// kWriteEvery before it, so a point costs its row and a share of a commit;
// the chunk's last write ends the sweep when it was the last chunk. A
// point stops as a job's run does: on a cancel (from any node), a lost
// lease (another node solves it) and shutdown (it is solved again by
// whoever holds the chunk next).
#include <algorithm>

#include <spdlog/spdlog.h>

#include "otoc/codec/codec.hpp"
#include "run_solve.hpp"
#include "sweeps.hpp"

namespace otoc::server {

namespace {

using Clock = std::chrono::steady_clock;

// Points of a chunk not yet written wait at most this long: the table and
// the progress of a sweep of slow points fill in, and a lost lease shows.
constexpr auto kWriteEvery = std::chrono::seconds(1);

// A claim found nothing: the next waits for the engine's work count to
// move, or this long (a signal missed).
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

  // Not before its document is read (under the service's mu_).
  bool taking() const { return sweep && !cancel && !lost && next < claim.todo.size(); }
};

Task SweepService::take(bool express) {
  if (express) return {};  // the express lane is for short jobs
  ChunkPtr k;
  {
    std::lock_guard lock(mu_);
    for (const auto& c : chunks_)  // the oldest chunk first
      if (c->taking()) {
        k = c;
        break;
      }
  }
  if (!k && !(k = claim_chunk())) return {};
  std::optional<std::size_t> index;
  {
    std::lock_guard lock(mu_);
    if (k->taking()) {
      index = k->claim.todo[k->next++];
      ++k->running;
    }
  }
  // Nothing to take (cancelled, lost, or every point stored): the chunk ends.
  if (!index) return [this, k](const Stop&) { write(k); };
  return [this, k, i = *index](const Stop& stop) { solve_point(k, i, stop); };
}

SweepService::ChunkPtr SweepService::claim_chunk() {
  const auto epoch = engine_.work_epoch();
  {
    std::lock_guard lock(mu_);
    if (idle_epoch_ == epoch && Clock::now() - idle_at_ < kClaimPoll) return nullptr;
  }
  std::optional<SweepChunk> got;
  try {
    got = engine_.claim_chunk();
  } catch (const std::exception& e) {
    spdlog::warn("cannot claim a sweep chunk: {}", e.what());
  }
  if (!got) {
    std::lock_guard lock(mu_);
    idle_epoch_ = epoch;
    idle_at_ = Clock::now();
    return nullptr;
  }
  auto k = std::make_shared<Chunk>();
  k->claim = std::move(*got);
  k->cancel = k->claim.cancel_requested;
  {
    // Listed before its sweep is read: a cancel after that read reaches it
    // through cancel_heard, one before it shows in the sweep's status.
    std::lock_guard lock(mu_);
    chunks_.push_back(k);
  }
  try {
    const EngineSweep s = find(k->claim.sweep_id);
    auto doc = document(s.record);
    std::lock_guard lock(mu_);
    if (s.record.status == JobStatus::cancelled) k->cancel = true;
    k->sweep = std::move(doc);
  } catch (const std::exception& e) {
    // Deleted meanwhile, or unreadable: its lease runs out.
    spdlog::warn("sweep {}: cannot solve its chunk: {}", k->claim.sweep_id, e.what());
    k->lost = true;
  }
  if (!k->claim.lost_error.empty()) {
    spdlog::warn("sweep {}: points {}-{} were claimed {} times; the {} without a row fail as lost",
                 k->claim.sweep_id, k->claim.lo, k->claim.hi - 1, k->claim.attempts,
                 k->claim.todo.size());
  } else {
    spdlog::info("sweep {}: points {}-{} running (attempt {})", k->claim.sweep_id, k->claim.lo,
                 k->claim.hi - 1, k->claim.attempts);
    spdlog::default_logger()->flush();  // as a job's start: named before it runs
  }
  return k;
}

void SweepService::solve_point(const ChunkPtr& k, std::size_t index, const Stop& stop) {
  PointOutcome outcome = PointEnd{};
  if (!k->claim.lost_error.empty()) {
    // Not solved again: it may be what stopped the nodes before.
    std::get<PointEnd>(outcome).row =
        codec::point_row(*k->sweep, index, {std::nullopt, k->claim.lost_error});
  } else {
    const auto held = limits_.budget.hold_memory(k->sweep->cost.point_bytes);  // the heaviest's
    const auto t0 = Clock::now();
    outcome = run_point(
        *k->sweep, index,
        [&] {
          if (k->cancel) return StopRequest::cancel;
          if (k->lost) return StopRequest::preempt;  // another node solves it now
          return stop.asked();
        },
        stop.timeout, limits_.budget.solve_threads);
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    if (std::holds_alternative<PointEnd>(outcome))
      metrics_.point_finished(seconds);
    else
      spdlog::log(k->lost ? spdlog::level::warn : spdlog::level::info,
                  "sweep {} point {} stopped after {:.3f} s ({})", k->claim.sweep_id, index,
                  seconds,
                  std::holds_alternative<Cancelled>(outcome) ? "cancelled"
                  : k->lost                                  ? "its chunk's lease was lost"
                                                             : "shutting down");
  }
  {
    std::lock_guard lock(mu_);
    if (auto* solved = std::get_if<PointEnd>(&outcome))
      k->unwritten.push_back(
          {{index, solved->ok ? JobStatus::succeeded : JobStatus::failed, dump(solved->row)},
           std::move(solved->result)});
    --k->running;
    // Shutdown: the chunk goes back to the queue once the workers stopped.
    if (std::holds_alternative<Preempted>(outcome) && !k->lost) return;
  }
  write(k);
}

void SweepService::write(const ChunkPtr& k, ChunkEnd when_over) {
  std::lock_guard order(k->write_mu);
  std::vector<ChunkPoint> points;
  ChunkEnd end = ChunkEnd::none;
  bool lost = false;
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
    if (k->lost) {  // another node has the chunk now, or none can solve it here
      if (k->ended) std::erase(chunks_, k);
      lost = true;
    }
  }
  if (lost) return engine_.forget(k->claim.token);
  const std::size_t n = points.size();
  engine_.write_chunk(k->claim, std::move(points), end, [this, k, n](const ChunkWrite& w) {
    if (!w.held)
      spdlog::warn("sweep {}: this node's lease on points {}-{} was lost; {} point(s) discarded",
                   k->claim.sweep_id, k->claim.lo, k->claim.hi - 1, n);
    if (w.ended) spdlog::info("sweep {} {}", k->claim.sweep_id, name(*w.ended));
    {
      std::lock_guard lock(mu_);
      if (!w.held) k->lost = true;
      if (w.cancel_requested) k->cancel = true;
      if (k->ended || !w.held) std::erase(chunks_, k);
    }
    if (w.ended) cv_finished_.notify_all();
  });
}

void SweepService::cancel_heard(const std::string& id) {
  std::lock_guard lock(mu_);
  for (auto& k : chunks_)
    if (k->claim.sweep_id == id) k->cancel = true;
}

void SweepService::lease_lost(std::int64_t token) {
  std::lock_guard lock(mu_);
  for (const auto& k : chunks_)
    if (k->claim.token == token && !k->ended && !k->lost.exchange(true))
      spdlog::warn("sweep {}: this node's lease on points {}-{} was lost; its points stop",
                   k->claim.sweep_id, k->claim.lo, k->claim.hi - 1);
}

void SweepService::stopping() {
  std::lock_guard lock(mu_);
  accepting_ = false;
}

void SweepService::drained() {
  // The chunks still held go back to the queue now, not when their leases
  // expire (the workers have stopped).
  std::vector<ChunkPtr> held;
  {
    std::lock_guard lock(mu_);
    held = chunks_;
  }
  for (const auto& k : held) write(k, ChunkEnd::release);
}

}  // namespace otoc::server
