#include "event_ring.hpp"

namespace otoc::server {

const char* name(EventKind k) {
  switch (k) {
    case EventKind::status: return "status";
    case EventKind::iteration: return "iteration";
    case EventKind::states: return "states";
    case EventKind::restart: return "restart";
    case EventKind::done: return "done";
    case EventKind::deleted: return "deleted";
    case EventKind::shutdown: return "shutdown";
  }
  return "?";
}

std::uint64_t EventRing::push(EventKind kind, nlohmann::json data) {
  events_.push_back({kind, ++last_, std::move(data)});
  if (events_.size() > kCapacity) events_.pop_front();
  return last_;
}

bool EventRing::since(std::uint64_t seq, std::vector<StreamEvent>& out) const {
  if (seq >= last_) return true;
  const std::uint64_t oldest = last_ + 1 - events_.size();  // numbers are consecutive
  if (events_.empty() || oldest > seq + 1) return false;
  for (auto it = events_.begin() + static_cast<std::ptrdiff_t>(seq + 1 - oldest);
       it != events_.end(); ++it)
    out.push_back(*it);
  return true;
}

bool EventRing::from_start(std::vector<StreamEvent>& out) const {
  if (events_.empty() || events_.front().kind != EventKind::status) return false;
  out.insert(out.end(), events_.begin(), events_.end());
  return true;
}

}  // namespace otoc::server
