#include "pg_pool.hpp"

#include <algorithm>
#include <cmath>
#include <thread>

#include "store.hpp"

namespace otoc::server::pg {

bool transient(const std::exception& e) {
  if (dynamic_cast<const pqxx::broken_connection*>(&e) ||
      dynamic_cast<const pqxx::in_doubt_error*>(&e))
    return true;
  if (const auto* s = dynamic_cast<const pqxx::sql_error*>(&e)) {
    const std::string& state = s->sqlstate();
    // 08: connection exception; 57P01-03: admin/crash shutdown, cannot connect now.
    return state.rfind("08", 0) == 0 || state == "57P01" || state == "57P02" || state == "57P03";
  }
  return false;
}

std::string with_connect_timeout(const std::string& url) {
  if (url.find("connect_timeout") != std::string::npos) return url;
  return url + (url.find('?') == std::string::npos ? "?" : "&") + "connect_timeout=3";
}

std::string with_session_timeouts(const std::string& url, double lease_s) {
  if (url.find("options=") != std::string::npos) return url;
  const long ms = std::lround(std::max(lease_s, 2.0) * 1000);
  return url + (url.find('?') == std::string::npos ? "?" : "&") +
         "options=-c%20idle_in_transaction_session_timeout%3D" + std::to_string(ms);
}

Pool::Pool(std::string url, std::string where, std::size_t max_idle,
           std::chrono::milliseconds max_backoff)
    : url_(std::move(url)),
      where_(std::move(where)),
      max_idle_(max_idle),
      max_backoff_(max_backoff) {}

std::unique_ptr<pqxx::connection> Pool::take() {
  {
    std::lock_guard lock(mu_);
    if (!idle_.empty()) {
      auto c = std::move(idle_.back());
      idle_.pop_back();
      return c;
    }
  }
  return std::make_unique<pqxx::connection>(url_);
}

void Pool::give_back(std::unique_ptr<pqxx::connection> c) {
  std::lock_guard lock(mu_);
  if (idle_.size() < max_idle_) idle_.push_back(std::move(c));
}

void Pool::failed(const std::exception& e, Clock::time_point deadline,
                  std::chrono::milliseconds& backoff) {
  if (dynamic_cast<const StoreError*>(&e)) throw;  // the call's own verdict
  if (!transient(e)) throw StoreError(std::string("postgresql: ") + e.what());
  {
    std::lock_guard lock(mu_);
    idle_.clear();  // after a restart every idle connection is dead
  }
  if (Clock::now() + backoff > deadline)
    throw StoreUnavailable("the PostgreSQL database " + where_ + " is unreachable: " + e.what());
  std::this_thread::sleep_for(backoff);
  backoff = backoff > max_backoff_ / 2 ? max_backoff_ : backoff * 2;
}

}  // namespace otoc::server::pg
