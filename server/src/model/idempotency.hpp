// Idempotency-Key, one rule for jobs and sweeps, on one node and on many:
// the first request with a key wins; a later one with the same body gets
// what the first got (its id, replayed); with another body a 422 that names
// the first's id; one that arrives while the first is still being committed
// waits for it, and is told to retry (503) if the first failed.
#pragma once

#include <condition_variable>
#include <map>
#include <mutex>
#include <optional>
#include <string>

#include "errors.hpp"

namespace otoc::server {

// The 422 of a key reused with another body; `first_id` is the id the key
// names ("job_id" or "sweep_id" in the problem, after `what`).
HttpError key_reused(const std::string& key, const std::string& what, const std::string& first_id);
// The 503 for a request whose key's first request failed.
HttpError key_first_failed();

// One node's keys (its store's unique constraint is the backstop).
class IdempotencyKeys {
 public:
  explicit IdempotencyKeys(std::string what) : what_(std::move(what)) {}

  // The key's first request: reserves it for `id` (nullopt: go on and
  // commit). A later one: the first's id once committed, waiting while it
  // is being committed; throws key_reused for another body, key_first_failed
  // when the first failed meanwhile.
  std::optional<std::string> admit(const std::string& key, const std::string& request,
                                   const std::string& id);
  void committed(const std::string& key);
  void failed(const std::string& key);  // the first's commit threw: the key is free again
  void forget(const std::string& key);  // its job or sweep is gone
  // A stored key, at start.
  void restore(const std::string& key, const std::string& id, const std::string& request);

 private:
  struct Entry {
    std::string id, request;
    bool committed = false;
  };
  const std::string what_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, Entry> keys_;
};

}  // namespace otoc::server
