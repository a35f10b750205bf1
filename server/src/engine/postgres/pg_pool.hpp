// A small pool of PostgreSQL connections and the retry around each use of
// one, for the engine's calls (pg_engine.cpp): take an idle connection or
// open one, run the call, give the connection back. A transient error
// (pg::transient: the connection, not the statement, failed) empties the
// pool, since after a restart every idle connection is dead, and the call
// runs again on a new one after a backoff (20 ms, doubling up to a cap)
// until the deadline, then StoreUnavailable (the API's 503). Any other
// error is a StoreError; a StoreError the call throws (a record this
// version cannot read) passes.
#pragma once

#include <chrono>
#include <exception>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <pqxx/pqxx>

namespace otoc::server::pg {

// Worth retrying: the connection, not the statement, failed.
bool transient(const std::exception&);

// `url` with connect_timeout=3 unless it sets one: an unreachable server
// fails a connection attempt in seconds, not at the TCP timeout.
std::string with_connect_timeout(const std::string& url);

// `url` with the session settings every connection of a node runs under:
// a transaction left idle for a lease (`lease_s`, at least 2 s) is ended by
// PostgreSQL, connection and all. A node stopped inside a transaction (a
// SIGSTOP, a VM paused, a thread starved) then no longer holds its locks,
// the housekeeping lock or a row's, past the point where its own leases
// would have run out: without it, one frozen node stopped rescue
// cluster-wide. A URL that sets libpq `options` itself is left as it is.
std::string with_session_timeouts(const std::string& url, double lease_s);

class Pool {
 public:
  using Clock = std::chrono::steady_clock;

  // `url` as libpq reads it (with_connect_timeout applied), `where` the URL
  // without its password (for messages); at most `max_idle` idle
  // connections kept, backoffs of at most `max_backoff`.
  Pool(std::string url, std::string where, std::size_t max_idle,
       std::chrono::milliseconds max_backoff);

  // f(connection), retried as above until `deadline`.
  template <typename F>
  auto with_connection(Clock::time_point deadline, F f)
      -> decltype(f(std::declval<pqxx::connection&>())) {
    auto backoff = std::chrono::milliseconds(20);
    for (;;) {
      std::unique_ptr<pqxx::connection> c;
      try {
        c = take();
        auto out = f(*c);
        give_back(std::move(c));
        return out;
      } catch (const std::exception& e) {
        // The connection may be mid-transaction; it is dropped with `c`.
        failed(e, deadline, backoff);
      }
    }
  }

 private:
  std::unique_ptr<pqxx::connection> take();
  void give_back(std::unique_ptr<pqxx::connection>);
  // Throws what the failure `e` of an attempt becomes, or sleeps `backoff`
  // (and doubles it) when there is time for another attempt.
  void failed(const std::exception& e, Clock::time_point deadline,
              std::chrono::milliseconds& backoff);

  const std::string url_, where_;
  const std::size_t max_idle_;
  const std::chrono::milliseconds max_backoff_;
  std::mutex mu_;
  std::vector<std::unique_ptr<pqxx::connection>> idle_;
};

}  // namespace otoc::server::pg
