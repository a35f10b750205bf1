// Idempotency-Key, one rule for jobs and sweeps, on one node and on many:
// the first request with a key wins; a later one with the same body gets
// what the first got (its id, replayed); with another body a 422 that names
// the first's id; one that arrives while the first is still being committed
// waits for it, and goes on as the first if the first was refused or failed
// (as a database's unique constraint lets the second insert in).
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
// The 503 for a request whose key's first request is gone (deleted meanwhile).
HttpError key_first_failed();

// One node's keys, for the local engine (a database's unique constraint
// decides on many nodes).
class IdempotencyKeys {
 public:
  // The key's first request: reserves it for `id` (nullopt: go on and
  // commit). A later one: the first's id once committed, waiting while it
  // is being committed; the first again (nullopt) when that one failed.
  std::optional<std::string> admit(const std::string& key, const std::string& id);
  void committed(const std::string& key);
  void failed(const std::string& key);  // the first's commit threw: the key is free again
  void forget(const std::string& key);  // its job or sweep is gone
  void restore(const std::string& key, const std::string& id);  // a stored key, at start

 private:
  struct Entry {
    std::string id;
    bool committed = false;
  };
  std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, Entry> keys_;
};

}  // namespace otoc::server
