#include "idempotency.hpp"

namespace otoc::server {

HttpError key_reused(const std::string& key, const std::string& what, const std::string& first_id) {
  auto e = unprocessable("Idempotency-Key '" + key + "' was used before with a different body");
  e.extra[what + "_id"] = first_id;
  return e;
}

HttpError key_first_failed() {
  return unavailable("retry", "the first request with this key failed", 1);
}

std::optional<std::string> IdempotencyKeys::admit(const std::string& key, const std::string& id) {
  std::unique_lock lock(mu_);
  for (;;) {
    auto it = keys_.find(key);
    if (it == keys_.end()) {  // the first, or the first was refused or failed: this one is
      keys_.emplace(key, Entry{id, false});
      return std::nullopt;
    }
    if (it->second.committed) return it->second.id;
    cv_.wait(lock);
  }
}

void IdempotencyKeys::committed(const std::string& key) {
  {
    std::lock_guard lock(mu_);
    if (auto it = keys_.find(key); it != keys_.end()) it->second.committed = true;
  }
  cv_.notify_all();
}

void IdempotencyKeys::failed(const std::string& key) { forget(key); }

void IdempotencyKeys::forget(const std::string& key) {
  {
    std::lock_guard lock(mu_);
    keys_.erase(key);
  }
  cv_.notify_all();
}

void IdempotencyKeys::restore(const std::string& key, const std::string& id) {
  std::lock_guard lock(mu_);
  keys_[key] = Entry{id, true};
}

}  // namespace otoc::server
