#include "http_server.hpp"

#include <algorithm>
#include <cctype>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <functional>
#include <optional>
#include <string_view>
#include <system_error>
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
  // The last quarter of the slots is kept for clients holding few: a few
  // addresses each at their own cap cannot fill the server's. (A per-client
  // cap of the total says one client may have them all.)
  const int reserve = max_total_ / 4, few = std::max(1, max_total_ / 16);
  if (max_per_address_ < max_total_ && total_ >= max_total_ - reserve && mine >= few) {
    if (why)
      *why = "this client has " + std::to_string(mine) + " open, and the server's last " +
             std::to_string(reserve) + " are kept for clients with fewer than " +
             std::to_string(few) + "; close one first";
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
      if (jobs_.size() > idle_ && threads_.size() < max_) {
        // Under a process limit (a container's pids limit) the system may
        // refuse a thread: the connection then waits for a busy one, and the
        // pool stops growing, rather than the exception ending the server.
        try {
          spawn();
        } catch (const std::system_error&) {
        }
      }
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

bool ieq(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

// RFC 9110's tchar: what a method and a field name are made of.
bool is_tchar(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) ||
         std::string_view("!#$%&'*+-.^_`|~").find(c) != std::string_view::npos;
}

std::string byte_size(std::size_t n) {
  if (n >= (1u << 20) && n % (1u << 20) == 0) return std::to_string(n >> 20) + " MiB";
  return std::to_string(n) + " bytes";
}

// Checks a request's head as it arrives, before httplib reads it, and
// refuses what httplib would read differently from a proxy in front of it,
// or keep without bound. It takes the bytes as they are received, a buffer
// at a time (httplib reads the head one byte per call: a check per call
// cost a tenth of a poll's instructions), up to the head's blank line.
class HeadGuard {
 public:
  HeadGuard(const ConnectionLimits& limits, std::size_t max_body)
      : limits_(limits), max_body_(max_body) {}

  void reset() {
    line_.clear();
    method_.clear();
    lines_ = 0;
    bytes_ = 0;
    length_.reset();
    chunked_ = after_cr_ = done_ = false;
    refusal_.reset();
  }
  bool done() const { return done_; }
  const std::optional<Refusal>& refusal() const { return refusal_; }

  // Checks p[0..n) in order; returns how many of them are the head's and
  // sound: up to its blank line, or up to the byte it refuses.
  std::size_t scan(const char* p, std::size_t n) {
    std::size_t i = 0;
    while (i < n && !done_ && !refusal_) {
      // A run of the line's bytes, up to a CR, an LF or a NUL.
      std::size_t j = i;
      while (!after_cr_ && j < n &&
             (static_cast<unsigned char>(p[j]) > '\r' ||
              (p[j] != '\0' && p[j] != '\n' && p[j] != '\r')))
        ++j;
      if (j > i) {
        // The limits, at the byte that passes one (a line counts its CRLF,
        // as httplib counts it; the head's first).
        const auto& l = limits_;
        const std::size_t head = bytes_ < l.max_head_bytes ? l.max_head_bytes - bytes_ : 0;
        const std::size_t line =
            line_.size() + 3 <= l.max_line_bytes ? l.max_line_bytes - 2 - line_.size() : 0;
        const std::size_t room = std::min(head, line);
        line_.append(p + i, std::min(j - i, room));
        bytes_ += std::min(j - i, room);
        if (j - i > room) {
          ++bytes_;
          if (head <= line)
            refuse(431, "the request's head is longer than " + byte_size(l.max_head_bytes));
          else
            refuse(lines_ == 0 ? 414 : 431, (lines_ == 0 ? "the request line is longer than "
                                                         : "a header line is longer than ") +
                                                byte_size(l.max_line_bytes));
          return i + room;
        }
        i = j;
        if (i == n) break;
      }
      const char c = p[i];
      ++bytes_;
      if (c == '\0') {
        refuse(400, "a NUL byte in the request's head");
      } else if (after_cr_) {
        after_cr_ = false;
        if (c != '\n')
          refuse(400, "a CR not followed by LF in the request's head");
        else
          end_line();
      } else if (c == '\n') {
        refuse(400, "a line of the request's head ends with LF alone, not CRLF");
      } else {
        after_cr_ = true;  // a CR
      }
      if (refusal_) return i;
      ++i;
    }
    return i;
  }

 private:
  bool refuse(int status, std::string detail) {
    refusal_ = Refusal{status, std::move(detail)};
    return false;
  }

  void end_line() {
    const std::string_view line = line_;
    if (lines_++ == 0) {
      method_ = line.substr(0, line.find(' '));
    } else if (line.empty()) {
      end_head();
    } else if (lines_ > static_cast<std::size_t>(limits_.max_header_lines) + 1) {
      refuse(431, "more than " + std::to_string(limits_.max_header_lines) + " header lines");
    } else if (line.front() == ' ' || line.front() == '\t') {
      refuse(400, "a header line starts with whitespace (obs-fold), which is not accepted");
    } else {
      field(line);
    }
    line_.clear();
  }

  void field(std::string_view line) {
    const auto colon = line.find(':');
    const std::string_view name = line.substr(0, colon);
    if (colon == std::string_view::npos || name.empty() ||
        !std::all_of(name.begin(), name.end(), is_tchar)) {
      refuse(400, "a header line is not 'name: value': '" +
                      std::string(line.substr(0, std::min<std::size_t>(line.size(), 64))) + "'");
      return;
    }
    std::string_view value = line.substr(colon + 1);
    while (!value.empty() && (value.front() == ' ' || value.front() == '\t'))
      value.remove_prefix(1);
    while (!value.empty() && (value.back() == ' ' || value.back() == '\t')) value.remove_suffix(1);
    if (ieq(name, "Transfer-Encoding")) {
      chunked_ = true;
    } else if (ieq(name, "Content-Length")) {
      if (value.empty() || value.size() > 18 ||
          !std::all_of(value.begin(), value.end(), [](char ch) { return ch >= '0' && ch <= '9'; }))
        return void(refuse(400, "Content-Length '" + std::string(value) + "' is not a number"));
      const auto n = std::stoull(std::string(value));
      if (length_ && *length_ != n)
        return void(refuse(400, "two different Content-Length headers"));
      length_ = n;
    }
  }

  void end_head() {
    done_ = true;
    const bool has_body = chunked_ || length_.value_or(0) > 0;
    const bool takes_body =
        method_ == "POST" || method_ == "PUT" || method_ == "PATCH" || method_ == "DELETE";
    // A chunked body is never read (with or without a Content-Length beside
    // it, which would frame it twice): the connection closes after the answer.
    if (has_body && !takes_body)
      refuse(400, "a " + method_ + " request has no body, and this one declares one");
    else if (chunked_)
      refuse(411, "send the body with a Content-Length (at most " + byte_size(max_body_) +
                      "), not chunked");
    else if (length_.value_or(0) > max_body_)
      refuse(413, "the declared body of " + std::to_string(*length_) + " bytes is over " +
                      byte_size(max_body_));
  }

  const ConnectionLimits& limits_;
  const std::size_t max_body_;
  std::string line_, method_;
  std::size_t lines_ = 0, bytes_ = 0;
  std::optional<unsigned long long> length_;
  bool chunked_ = false, after_cr_ = false, done_ = false;
  std::optional<Refusal> refusal_;
};

// A connection's socket with one read buffer for its whole life, a
// deadline for the request being read, and its head's guard.
class ConnectionStream final : public httplib::Stream {
 public:
  ConnectionStream(socket_t sock, int read_ms, int write_ms, HeadGuard& guard)
      : sock_(sock), read_ms_(read_ms), write_ms_(write_ms), guard_(guard) {}

  void begin_request(Clock::time_point deadline) {
    deadline_ = deadline;
    expired_ = false;
    written_ = 0;
    guard_.reset();
    checked_ = pos_;
  }
  const std::optional<Refusal>& refusal() const { return guard_.refusal(); }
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
      // The bytes are nearly always there already (the connection's wait saw
      // them arrive): a poll only when a read finds none.
      ssize_t n = receive(MSG_DONTWAIT);
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        const bool by_deadline = left.count() <= read_ms_;
        const int ms = static_cast<int>(std::min<long long>(read_ms_, left.count()));
        const int ready = poll_one(sock_, POLLIN, ms);
        if (ready <= 0) {
          if (ready == 0 && by_deadline) expired_ = true;
          return -1;
        }
        n = receive(0);
      }
      if (n <= 0) return n;
      pos_ = checked_ = 0;
      len_ = static_cast<std::size_t>(n);
    }
    std::size_t n = std::min(size, len_ - pos_);
    if (!guard_.done() || guard_.refusal()) {  // the head: only what the guard passed
      if (checked_ == pos_) checked_ = pos_ + guard_.scan(buf_ + pos_, len_ - pos_);
      n = std::min(n, checked_ - pos_);
      if (n == 0) return -1;  // refused here
    }
    std::memcpy(ptr, buf_ + pos_, n);
    pos_ += n;
    return static_cast<ssize_t>(n);
  }

  // What fits in the socket's buffer goes at once (a poll first would only
  // say that it fits); with no room, a wait of up to the write timeout for
  // some. The rest is one blocking send, so a client that reads slowly gets
  // the whole answer however long it takes.
  ssize_t write(const char* ptr, std::size_t size) override {
    ssize_t n = send_some(ptr, size, MSG_DONTWAIT);
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      if (!is_writable()) return -1;
      n = 0;
    }
    if (n >= 0 && static_cast<std::size_t>(n) < size) {
      const ssize_t rest = send_some(ptr + n, size - static_cast<std::size_t>(n), 0);
      if (rest < 0 && n == 0) return -1;
      n += std::max<ssize_t>(rest, 0);
    }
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
  ssize_t receive(int flags) {
    ssize_t n;
    do n = ::recv(sock_, buf_, sizeof buf_, flags);
    while (n < 0 && errno == EINTR);
    return n;
  }
  ssize_t send_some(const char* ptr, std::size_t size, int flags) {
    ssize_t n;
    do n = ::send(sock_, ptr, size, MSG_NOSIGNAL | flags);
    while (n < 0 && errno == EINTR);
    return n;
  }

  socket_t sock_;
  int read_ms_, write_ms_;
  char buf_[16 * 1024];
  std::size_t pos_ = 0, len_ = 0;
  std::size_t checked_ = 0;  // buf_ before it: passed by the guard (while it reads a head)
  Clock::time_point deadline_ = Clock::time_point::max();
  bool expired_ = false;
  HeadGuard& guard_;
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
                        const std::string& detail, const std::string& extra_headers) {
  const std::string body = "{\"type\":\"urn:otoc:problem:" + slug + "\",\"title\":\"" + reason +
                           "\",\"status\":" + std::to_string(status) + ",\"detail\":\"" + detail +
                           "\"}";
  return "HTTP/1.1 " + std::to_string(status) + " " + reason +
         "\r\nContent-Type: application/problem+json\r\nConnection: close\r\n" + extra_headers +
         "Content-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body;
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

const Refusal* HttpServer::refusal() {
  return tl_stream && tl_stream->refusal() ? &*tl_stream->refusal() : nullptr;
}

bool HttpServer::client_gone() {
  if (!tl_stream) return false;
  const socket_t sock = tl_stream->socket();
  pollfd p{sock, POLLIN | POLLRDHUP, 0};
  if (::poll(&p, 1, 0) <= 0) return false;
  if (p.revents & (POLLHUP | POLLERR | POLLRDHUP)) return true;
  char c;  // readable: a pipelined request, or the end of the stream
  return ::recv(sock, &c, 1, MSG_PEEK | MSG_DONTWAIT) == 0;
}

void HttpServer::set_headers_of_every_answer(httplib::Headers headers) {
  raw_headers_.clear();
  for (const auto& [k, v] : headers) raw_headers_ += k + ": " + v + "\r\n";
  set_default_headers(std::move(headers));
}

bool HttpServer::process_and_close_socket(socket_t sock) {
  std::string address;
  int port = 0;
  address_of(sock, true, address, port);
  std::string why;
  auto slot = connections_.take(address, &why);
  if (!slot) {
    write_all(sock,
              raw_problem(503, "Service Unavailable", "too-many-connections",
                          "too many connections: " + why, "Retry-After: 1\r\n" + raw_headers_));
    lingering_close(sock);
    return false;
  }

  const auto ms = [](time_t s, time_t us) { return static_cast<int>(s * 1000 + us / 1000); };
  HeadGuard guard(limits_, payload_max_length_);
  ConnectionStream strm(sock, ms(read_timeout_sec_, read_timeout_usec_),
                        ms(write_timeout_sec_, write_timeout_usec_), guard);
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
                                  "the request did not arrive in time", raw_headers_));
    if (strm.expired() || strm.refusal() || tl_close_after) {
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
