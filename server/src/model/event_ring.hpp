// A job's recent events for its Server-Sent Event streams, numbered by a
// sequence that only grows. Each stream remembers the last number it sent
// and asks for what came after (as cpp-httplib's example/ssesvr.cc
// EventDispatcher does with its id), so one ring serves any number of
// streams at their own pace. It has no lock of its own: the job service's
// mutex guards it with the rest of the job.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

namespace otoc::server {

// status: a status body (first on every stream, and when a job starts running
// or a stream fell behind); iteration: one iterate; states: u_0's states
// (a preview before the result); restart: the iterates so far are
// abandoned; done, deleted, shutdown: the stream's last event.
enum class EventKind { status, iteration, states, restart, done, deleted, shutdown };
const char* name(EventKind);

// The SSE id of a stream's `done`: the same on every node and after a
// restart. The numbers of the other events are one node's ring's (a node
// that never followed the job, or restarted, numbers from 1), so only this
// id tells, wherever a client reconnects, that it saw the end (204) and no
// other id ever hides `done` from it.
inline constexpr const char* kDoneEventId = "done";

struct StreamEvent {
  EventKind kind = EventKind::status;
  std::optional<std::uint64_t> seq;  // the SSE id: where in the job's sequence; none for
                                     // done (its id is kDoneEventId), deleted and
                                     // shutdown
  nlohmann::json data;
};

class EventRing {
 public:
  static constexpr std::size_t kCapacity = 512;  // per job, for streams that fall behind

  // Numbers the event (one more than the last) and keeps it, dropping the
  // oldest beyond the capacity. Returns its number.
  std::uint64_t push(EventKind, nlohmann::json data);
  std::uint64_t last_seq() const { return last_; }

  // Appends the events numbered after `seq`, oldest first. False when some of
  // them were already dropped (the stream fell too far behind): then nothing
  // is appended, and the caller sends the current state instead.
  bool since(std::uint64_t seq, std::vector<StreamEvent>& out) const;
  // Appends every event kept, oldest first, when the oldest is a status
  // event (the ring still holds the attempt from its start, so a stream
  // opened late sees k = 0 onwards); otherwise appends nothing and is false.
  bool from_start(std::vector<StreamEvent>& out) const;
  // Appends every event kept, oldest first (a replay for another node).
  void held(std::vector<StreamEvent>& out) const {
    out.insert(out.end(), events_.begin(), events_.end());
  }

 private:
  std::uint64_t last_ = 0;
  std::deque<StreamEvent> events_;
};

}  // namespace otoc::server
