// The connection layer under cpp-httplib's request handling (0.11, which
// has no whole-request deadline, no connection caps and a fixed pool).
//
// - Connection threads start on demand up to the connection cap, so
//   event streams, slow clients and idle keep-alive connections never leave
//   a poll waiting for a thread (`--http-threads` are kept ready).
// - At most `max_connections` are open, `max_connections_per_client` from
//   one address; a connection beyond either is answered `503` at once.
// - One request's headers and body must arrive within `request_timeout`
//   in all (a client sending a byte now and then is cut off with `408`).
// - A connection keeps its read buffer from one request to the next, so a
//   pipelined request is answered, not lost with httplib's per-request buffer.
// - A handler can ask for the connection to be closed after its answer (a
//   request whose body was left unread), and the close then lets the client
//   read that answer (shutdown for writing, drain, close).
// - A request's head is checked as it arrives, before httplib parses it
//   (httplib skips lines it cannot read and never reads a GET's body, so a
//   proxy and httplib could frame one byte stream as different requests):
//   too many or too long header lines, obs-fold, a NUL, a CR or LF alone, a
//   malformed field, a body on a method without one, two framings, a
//   chunked body, a declared length over the limit. The request is then
//   refused (`refusal()` says how) and its connection closed.
#pragma once

#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include <httplib.h>

namespace otoc::server {

// Slots held per client address, with a total and a per-address cap
// (connections, event streams); with a per-address cap below the total,
// the last quarter of the total is kept for addresses holding fewer than a
// sixteenth of it, so that a few clients at their own caps leave room for
// the others.
class AddressSlots {
 public:
  AddressSlots(int max_total, int max_per_address)
      : max_total_(max_total), max_per_address_(max_per_address) {}
  // False when a cap is reached; `why` then names it.
  bool acquire(const std::string& address, std::string* why = nullptr);
  void release(const std::string& address);

  // RAII: a slot released on destruction; null when refused.
  struct Slot {
    AddressSlots* owner;
    std::string address;
    ~Slot() { owner->release(address); }
  };
  std::shared_ptr<Slot> take(const std::string& address, std::string* why = nullptr);

 private:
  std::mutex mu_;
  std::map<std::string, int> by_address_;
  int total_ = 0;
  int max_total_, max_per_address_;
};

// Why the connection layer refused a request's head: the status to answer
// and what to tell the client.
struct Refusal {
  int status = 400;
  std::string detail;
};

struct ConnectionLimits {
  int threads_ready = 64;
  int max_connections = 800;
  int max_per_client = 400;
  std::chrono::milliseconds request_timeout{10'000};
  // A request's head: header lines, the bytes of one line, of all of it.
  int max_header_lines = 100;
  std::size_t max_line_bytes = 8192;
  std::size_t max_head_bytes = 64 * 1024;
};

class HttpServer : public httplib::Server {
 public:
  explicit HttpServer(ConnectionLimits);

  // Called on a connection's thread, from a handler: close the connection
  // once this answer is written.
  static void close_after_response();
  // On a connection's thread: the current request ran out of time.
  static bool request_timed_out();
  // On a connection's thread: why the current request's head was refused,
  // or null.
  static const Refusal* refusal();
  // On a connection's thread: the client has closed the connection (a
  // handler's long computation may stop, nobody will read its answer).
  static bool client_gone();

  // Headers on every answer, httplib's and the connection layer's own (a
  // 503 beyond the connection caps, a 408).
  void set_headers_of_every_answer(httplib::Headers);

  // httplib listens with a backlog of 5, so a burst of connections waits
  // for SYN retries (1 s, 3 s, ...); call after binding.
  void widen_backlog();

 private:
  bool process_and_close_socket(socket_t sock) override;

  ConnectionLimits limits_;
  AddressSlots connections_;
  std::string raw_headers_;  // set_headers_of_every_answer's, as header lines
};

}  // namespace otoc::server
