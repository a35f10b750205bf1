#include "http_server.hpp"

#include <algorithm>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <functional>
#include <thread>
#include <vector>

#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

namespace otoc::server {

using Clock = std::chrono::steady_clock;

bool AddressSlots::acquire(const std::string& address, std::string* why) {
  std::lock_guard lock(mu_);
  if (total_ >= max_total_) {
    if (why) *why = "the server has " + std::to_string(max_total_) + " open; retry later";
    return false;
  }
  int& mine = by_address_[address];
  if (mine >= max_per_address_) {
    if (why)
      *why = "this client has " + std::to_string(max_per_address_) + " open; close one first";
    if (mine == 0) by_address_.erase(address);
    return false;
  }
  ++mine;
  ++total_;
  return true;
}

void AddressSlots::release(const std::string& address) {
  std::lock_guard lock(mu_);
  auto it = by_address_.find(address);
  if (it == by_address_.end()) return;
  if (--it->second == 0) by_address_.erase(it);
  --total_;
}

int AddressSlots::held() const {
  std::lock_guard lock(mu_);
  return total_;
}

int AddressSlots::held(const std::string& address) const {
  std::lock_guard lock(mu_);
  auto it = by_address_.find(address);
  return it == by_address_.end() ? 0 : it->second;
}

std::shared_ptr<AddressSlots::Slot> AddressSlots::take(const std::string& address,
                                                       std::string* why) {
  if (!acquire(address, why)) return nullptr;
  return std::shared_ptr<Slot>(new Slot{this, address});
}

namespace {

// Threads start when a connection finds none idle, up to `max`; `ready` of
// them stay, the others end after a minute idle.
class ElasticPool final : public httplib::TaskQueue {
 public:
  ElasticPool(std::size_t ready, std::size_t max) : ready_(ready), max_(std::max(ready, max)) {
    std::lock_guard lock(mu_);
    for (std::size_t i = 0; i < ready_; ++i) spawn();
  }
  ~ElasticPool() override { shutdown(); }

  void enqueue(std::function<void()> fn) override {
    {
      std::lock_guard lock(mu_);
      jobs_.push_back(std::move(fn));
      reap();
      if (jobs_.size() > idle_ && threads_.size() < max_) spawn();
    }
    cv_.notify_one();
  }

  void shutdown() override {
    {
      std::lock_guard lock(mu_);
      if (stop_ && threads_.empty()) return;
      stop_ = true;
    }
    cv_.notify_all();
    std::map<std::thread::id, std::thread> all;
    {
      std::lock_guard lock(mu_);
      all.swap(threads_);
    }
    for (auto& [id, t] : all) t.join();
  }

 private:
  void spawn() {  // under mu_
    std::thread t([this] { run(); });
    auto id = t.get_id();
    threads_.emplace(id, std::move(t));
  }

  void reap() {  // under mu_: join threads that ended idle
    for (auto id : retired_) {
      auto it = threads_.find(id);
      if (it != threads_.end()) {
        it->second.join();
        threads_.erase(it);
      }
    }
    retired_.clear();
  }

  void run() {
    std::unique_lock lock(mu_);
    for (;;) {
      ++idle_;
      bool woken =
          cv_.wait_for(lock, std::chrono::seconds(60), [&] { return stop_ || !jobs_.empty(); });
      --idle_;
      if (jobs_.empty()) {
        if (stop_) return;
        if (!woken && threads_.size() - retired_.size() > ready_) {
          retired_.push_back(std::this_thread::get_id());
          return;
        }
        continue;
      }
      auto fn = std::move(jobs_.front());
      jobs_.pop_front();
      lock.unlock();
      fn();
      lock.lock();
    }
  }

  const std::size_t ready_, max_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> jobs_;
  std::map<std::thread::id, std::thread> threads_;
  std::vector<std::thread::id> retired_;
  std::size_t idle_ = 0;
  bool stop_ = false;
};

int poll_one(socket_t sock, short events, int ms) {
  pollfd p{sock, events, 0};
  for (;;) {
    int r = ::poll(&p, 1, ms);
    if (r < 0 && errno == EINTR) continue;
    if (r > 0 && (p.revents & (POLLERR | POLLNVAL))) return -1;
    return r;
  }
}

void address_of(socket_t sock, bool peer, std::string& ip, int& port) {
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  int r = peer ? ::getpeername(sock, reinterpret_cast<sockaddr*>(&addr), &len)
               : ::getsockname(sock, reinterpret_cast<sockaddr*>(&addr), &len);
  ip.clear();
  port = 0;
  if (r != 0) return;
  char host[NI_MAXHOST], serv[NI_MAXSERV];
  if (::getnameinfo(reinterpret_cast<sockaddr*>(&addr), len, host, sizeof host, serv, sizeof serv,
                    NI_NUMERICHOST | NI_NUMERICSERV) == 0) {
    ip = host;
    port = std::atoi(serv);
  }
}

// A connection's socket with one read buffer for its whole life, and a
// deadline for the request being read.
class ConnectionStream final : public httplib::Stream {
 public:
  ConnectionStream(socket_t sock, int read_ms, int write_ms)
      : sock_(sock), read_ms_(read_ms), write_ms_(write_ms) {}

  void begin_request(Clock::time_point deadline) {
    deadline_ = deadline;
    expired_ = false;
    written_ = 0;
  }
  bool buffered() const { return pos_ < len_; }
  bool expired() const { return expired_; }
  std::size_t written() const { return written_; }

  bool is_readable() const override { return buffered() || poll_one(sock_, POLLIN, read_ms_) > 0; }
  bool is_writable() const override { return poll_one(sock_, POLLOUT, write_ms_) > 0; }

  ssize_t read(char* ptr, std::size_t size) override {
    if (!buffered()) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline_ - Clock::now());
      if (left.count() <= 0) {
        expired_ = true;
        return -1;
      }
      const bool by_deadline = left.count() <= read_ms_;
      const int ms = static_cast<int>(std::min<long long>(read_ms_, left.count()));
      const int ready = poll_one(sock_, POLLIN, ms);
      if (ready <= 0) {
        if (ready == 0 && by_deadline) expired_ = true;
        return -1;
      }
      ssize_t n;
      do n = ::recv(sock_, buf_, sizeof buf_, 0);
      while (n < 0 && errno == EINTR);
      if (n <= 0) return n;
      pos_ = 0;
      len_ = static_cast<std::size_t>(n);
    }
    const std::size_t n = std::min(size, len_ - pos_);
    std::memcpy(ptr, buf_ + pos_, n);
    pos_ += n;
    return static_cast<ssize_t>(n);
  }

  ssize_t write(const char* ptr, std::size_t size) override {
    if (!is_writable()) return -1;
    ssize_t n;
    do n = ::send(sock_, ptr, size, MSG_NOSIGNAL);
    while (n < 0 && errno == EINTR);
    if (n > 0) written_ += static_cast<std::size_t>(n);
    return n;
  }

  // Looked up once per connection, not per request.
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    if (remote_ip_.empty()) address_of(sock_, true, remote_ip_, remote_port_);
    ip = remote_ip_;
    port = remote_port_;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    if (local_ip_.empty()) address_of(sock_, false, local_ip_, local_port_);
    ip = local_ip_;
    port = local_port_;
  }
  socket_t socket() const override { return sock_; }

 private:
  socket_t sock_;
  int read_ms_, write_ms_;
  char buf_[16 * 1024];
  std::size_t pos_ = 0, len_ = 0;
  Clock::time_point deadline_ = Clock::time_point::max();
  bool expired_ = false;
  std::size_t written_ = 0;
  mutable std::string remote_ip_, local_ip_;
  mutable int remote_port_ = 0, local_port_ = 0;
};

thread_local bool tl_close_after = false;
thread_local const ConnectionStream* tl_stream = nullptr;

void write_all(socket_t sock, const std::string& s) {
  std::size_t off = 0;
  while (off < s.size()) {
    if (poll_one(sock, POLLOUT, 1000) <= 0) return;
    ssize_t n = ::send(sock, s.data() + off, s.size() - off, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    off += static_cast<std::size_t>(n);
  }
}

std::string raw_problem(int status, const char* reason, const std::string& slug,
                        const std::string& detail, const char* extra_headers) {
  const std::string body = "{\"type\":\"urn:otoc:problem:" + slug + "\",\"title\":\"" + reason +
                           "\",\"status\":" + std::to_string(status) + ",\"detail\":\"" + detail +
                           "\"}";
  return "HTTP/1.1 " + std::to_string(status) + " " + reason +
         "\r\nContent-Type: application/problem+json\r\nConnection: close\r\n" + extra_headers +
         "X-Content-Type-Options: nosniff\r\nContent-Length: " + std::to_string(body.size()) +
         "\r\n\r\n" + body;
}

// Ends a connection whose client may still be sending (a request left
// unread): stop writing, read and drop what arrives for a moment, then
// close, so that the client gets the answer and not a reset.
void lingering_close(socket_t sock) {
  ::shutdown(sock, SHUT_WR);
  char sink[4096];
  const auto until = Clock::now() + std::chrono::milliseconds(500);
  std::size_t dropped = 0;
  while (Clock::now() < until && dropped < (1u << 20)) {
    if (poll_one(sock, POLLIN, 50) <= 0) continue;
    ssize_t n = ::recv(sock, sink, sizeof sink, 0);
    if (n <= 0) break;
    dropped += static_cast<std::size_t>(n);
  }
  ::close(sock);
}

}  // namespace

HttpServer::HttpServer(ConnectionLimits limits)
    : limits_(limits), connections_(limits.max_connections, limits.max_per_client) {
  // A few threads more than the cap, so that the connections beyond it get
  // their 503 at once.
  const auto ready = static_cast<std::size_t>(limits_.threads_ready);
  const auto max = static_cast<std::size_t>(limits_.max_connections) + 16;
  new_task_queue = [ready, max] { return new ElasticPool(ready, max); };
}

void HttpServer::widen_backlog() {
  if (svr_sock_ != INVALID_SOCKET) ::listen(svr_sock_, SOMAXCONN);
}

void HttpServer::close_after_response() { tl_close_after = true; }

bool HttpServer::request_timed_out() { return tl_stream && tl_stream->expired(); }

bool HttpServer::process_and_close_socket(socket_t sock) {
  std::string address;
  int port = 0;
  address_of(sock, true, address, port);
  std::string why;
  auto slot = connections_.take(address, &why);
  if (!slot) {
    write_all(sock, raw_problem(503, "Service Unavailable", "too-many-connections",
                                "too many connections: " + why, "Retry-After: 1\r\n"));
    lingering_close(sock);
    return false;
  }

  const auto ms = [](time_t s, time_t us) { return static_cast<int>(s * 1000 + us / 1000); };
  ConnectionStream strm(sock, ms(read_timeout_sec_, read_timeout_usec_),
                        ms(write_timeout_sec_, write_timeout_usec_));
  tl_stream = &strm;
  bool ret = false, linger = false;
  std::size_t count = keep_alive_max_count_;
  const auto keep_alive = std::chrono::seconds(keep_alive_timeout_sec_);
  while (svr_sock_ != INVALID_SOCKET && count > 0) {
    // Wait for the next request (already buffered when pipelined), waking
    // now and then to notice a server that stops.
    bool ready = strm.buffered();
    for (auto until = Clock::now() + keep_alive; !ready && Clock::now() < until;) {
      if (svr_sock_ == INVALID_SOCKET) break;
      const int r = poll_one(sock, POLLIN, 20);
      if (r < 0) break;
      ready = r > 0;
    }
    if (!ready) break;
    strm.begin_request(Clock::now() + limits_.request_timeout);
    tl_close_after = false;
    bool closed = false;
    ret = process_request(strm, count == 1, closed, nullptr);
    if (strm.expired() && strm.written() == 0)
      write_all(sock, raw_problem(408, "Request Timeout", "request-timeout",
                                  "the request did not arrive in time", ""));
    if (strm.expired() || tl_close_after) {
      linger = true;
      break;
    }
    if (!ret || closed) break;
    --count;
  }
  tl_stream = nullptr;
  tl_close_after = false;
  if (linger) {
    lingering_close(sock);
  } else {
    ::shutdown(sock, SHUT_RDWR);
    ::close(sock);
  }
  return ret;
}

}  // namespace otoc::server
