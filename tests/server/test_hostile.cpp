// The HTTP service against hostile clients: event streams, slow clients, static
// files, the protocol and the contract, each as a client that misbehaves would try it.
// Raw sockets where httplib's client would not misbehave on request.
#include <doctest/doctest.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include "ids.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/codec/json_text.hpp"
#include "otoc/codec/sweep.hpp"
#include "otoc/cost.hpp"
#include "support.hpp"

using namespace test;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

namespace {

// A TCP connection to the test server from a chosen loopback address
// (all of 127/8 is this machine), so tests can be two clients.
struct Conn {
  int fd = -1;
  Conn(int port, const char* from = "127.0.0.1") {
    fd = ::socket(AF_INET, SOCK_STREAM, 0);
    REQUIRE(fd >= 0);
    sockaddr_in src{};
    src.sin_family = AF_INET;
    ::inet_pton(AF_INET, from, &src.sin_addr);
    REQUIRE(::bind(fd, reinterpret_cast<sockaddr*>(&src), sizeof src) == 0);
    sockaddr_in dst{};
    dst.sin_family = AF_INET;
    dst.sin_port = htons(static_cast<uint16_t>(port));
    ::inet_pton(AF_INET, "127.0.0.1", &dst.sin_addr);
    REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&dst), sizeof dst) == 0);
  }
  ~Conn() {
    if (fd >= 0) ::close(fd);
  }
  Conn(const Conn&) = delete;
  void send(const std::string& s) const {
    std::size_t off = 0;
    while (off < s.size()) {
      auto n = ::send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
      if (n <= 0) return;
      off += std::size_t(n);
    }
  }
  // Reads until `needle` arrives (returns all read so far), the peer closes,
  // or the timeout.
  std::string read_until(const std::string& needle, milliseconds timeout = milliseconds(5000)) {
    std::string got;
    auto until = Clock::now() + timeout;
    while (Clock::now() < until && (needle.empty() || got.find(needle) == std::string::npos)) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 20) <= 0) continue;
      char buf[8192];
      auto n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) {
        closed = true;
        break;
      }
      got.append(buf, std::size_t(n));
    }
    return got;
  }
  bool closed = false;
};

std::string get_request(const std::string& path, const std::string& extra = "") {
  return "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\n" + extra + "\r\n";
}

int count(const std::string& s, const std::string& needle) {
  int n = 0;
  for (auto p = s.find(needle); p != std::string::npos; p = s.find(needle, p + 1)) ++n;
  return n;
}

// p99 of the times taken by `probe`, in ms.
double p99_ms(std::vector<double> ms) {
  std::sort(ms.begin(), ms.end());
  return ms[std::min(ms.size() - 1, static_cast<std::size_t>(0.99 * double(ms.size())))];
}

std::vector<double> time_probes(httplib::Client& c, const std::vector<std::string>& paths,
                                int rounds) {
  std::vector<double> out;
  for (int i = 0; i < rounds; ++i)
    for (const auto& p : paths) {
      auto t0 = Clock::now();
      auto r = c.Get(p.c_str());
      out.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
      REQUIRE_MESSAGE(r, "no answer to " << p);
      CHECK(r->status == 200);
      std::this_thread::sleep_for(milliseconds(5));
    }
  return out;
}

// The first `event:` names on an SSE text, with their ids.
std::vector<std::pair<std::string, long>> events_of(const std::string& text) {
  std::vector<std::pair<std::string, long>> out;
  std::size_t p = 0;
  while ((p = text.find("event: ", p)) != std::string::npos) {
    auto eol = text.find('\n', p);
    std::string name = text.substr(p + 7, eol - p - 7);
    long id = -1;
    // done's id is "done", not a number of the ring: -1 as for no id.
    if (text.compare(eol + 1, 4, "id: ") == 0 && text.compare(eol + 5, 4, "done") != 0)
      id = std::stol(text.substr(eol + 5));
    out.emplace_back(name, id);
    p = eol;
  }
  return out;
}

json first_data(const std::string& text) {
  auto p = text.find("data: ");
  REQUIRE(p != std::string::npos);
  return json::parse(text.substr(p + 6, text.find('\n', p) - p - 6));
}

}  // namespace

// ---------------------------------------------------------------- JSON text

TEST_CASE("json text: depth 64 passes, 65 does not, and duplicates, trailing bytes, NUL, range") {
  using otoc::codec::JsonTextError;
  using otoc::codec::parse_json_text;
  auto nested = [](int n) { return std::string(n, '[') + std::string(n, ']'); };
  CHECK_NOTHROW(parse_json_text(nested(64)));
  CHECK_THROWS_AS(parse_json_text(nested(65)), JsonTextError);
  auto error_of = [](std::string_view text) {
    try {
      otoc::codec::parse_json_text(text);
    } catch (const JsonTextError& e) {
      return std::make_pair(e.pointer(), std::string(e.what()));
    }
    return std::make_pair(std::string("no error"), std::string());
  };
  CHECK(error_of(R"({"preset":"nope","preset":"fig4a"})").first == "/preset");
  CHECK(error_of(R"({"a":{"b~/":1,"b~/":2}})").first == "/a/b~0~1");
  CHECK(error_of(R"({"solver":{"alpha":1e309}})").first == "/solver/alpha");
  CHECK(error_of(R"({"solver":{"alpha":1e309}})").second.find("out of range") != std::string::npos);
  CHECK(error_of(R"({"A0":[1,2,-1e999]})").first == "/A0/2");
  CHECK(error_of(R"({"a":1} x)").first == "");
  CHECK(error_of(R"({"a":1} x)").second.find("end of input") != std::string::npos);
  CHECK(error_of(std::string_view("{\"a\":1}\0{\"b\":2}", 15)).second.find("NUL") !=
        std::string::npos);
  CHECK(error_of(std::string_view("{\"a\":\0 1}", 9)).second.find("NUL") != std::string::npos);
  CHECK(error_of(R"({"a":[1,{"b":[}]})").first == "/a/1/b/0");
  // Values, not spellings: 2.0 and 1e3 are integers, 2.5, 1e20 and -0.0 stay floats.
  auto j = parse_json_text(R"({"a":2.0,"b":1e3,"c":2.5,"d":1e20,"e":-0.0,"f":2})");
  CHECK(j["a"].is_number_integer());
  CHECK(j["b"] == 1000);
  CHECK(j["c"].is_number_float());
  CHECK(j["d"].is_number_float());
  CHECK(j["e"].is_number_float());
  CHECK(j.dump() == R"({"a":2,"b":1000,"c":2.5,"d":1e+20,"e":-0.0,"f":2})");
}

TEST_CASE("json text over HTTP: 400 with the pointer, and idempotency compares values") {
  TestServer s;
  auto& c = s.http();
  auto r = c.Post("/api/v1/jobs", R"({"preset":"nope","preset":"fig4a"})", "application/json");
  REQUIRE(r);
  CHECK(r->status == 400);
  CHECK(body_of(r)["errors"][0]["pointer"] == "/preset");
  r = c.Post("/api/v1/jobs", R"({"preset":"fig4a","overrides":{"solver":{"alpha":1e309}}})",
             "application/json");
  CHECK(r->status == 400);
  CHECK(body_of(r)["errors"][0]["pointer"] == "/overrides/solver/alpha");
  r = c.Post("/api/v1/jobs", std::string("{\"preset\":\"fig4a\"}\0junk", 23), "application/json");
  CHECK(r->status == 400);
  r = c.Post("/api/v1/jobs", std::string(64, '[') + std::string(64, ']'), "application/json");
  CHECK(r->status == 422);  // 64 levels are JSON; not a spec
  r = c.Post("/api/v1/jobs", std::string(65, '[') + std::string(65, ']'), "application/json");
  CHECK(r->status == 400);

  const httplib::Headers key = {{"Idempotency-Key", "values-not-text"}};
  auto a =
      c.Post("/api/v1/jobs", key, R"({"preset":"fig4a","overrides":{"solver":{"iterations":2}}})",
             "application/json");
  auto b =
      c.Post("/api/v1/jobs", key, R"({"preset":"fig4a","overrides":{"solver":{"iterations":2.0}}})",
             "application/json");
  REQUIRE(a);
  REQUIRE(b);
  CHECK(a->status == 202);
  CHECK_MESSAGE(b->status == 202, b->body);
  CHECK(b->get_header_value("Idempotent-Replayed") == "true");
  CHECK(body_of(a)["id"] == body_of(b)["id"]);
  auto other =
      c.Post("/api/v1/jobs", key, R"({"preset":"fig4a","overrides":{"solver":{"iterations":3}}})",
             "application/json");
  REQUIRE(other);
  CHECK(other->status == 422);
  // The problem title is the status line's phrase.
  CHECK(body_of(other)["title"] == other->reason);
}

// ---------------------------------------------------------------- event streams

TEST_CASE("event streams: capped per client and in all, 503 with Retry-After") {
  TestServer s([](auto& c) {
    c.workers = 1;
    c.max_streams = 3;
    c.max_streams_per_client = 2;
  });
  const std::string id = submit(s.http(), long_spec());
  const std::string path = "/api/v1/jobs/" + id + "/events";
  Conn a(s.port()), b(s.port());
  a.send(get_request(path));
  b.send(get_request(path));
  CHECK(a.read_until("event: status").find("200 OK") != std::string::npos);
  CHECK(b.read_until("event: status").find("200 OK") != std::string::npos);
  Conn third(s.port());  // the same client's third
  third.send(get_request(path));
  std::string refused = third.read_until("}");
  CHECK(refused.find("503 Service Unavailable") != std::string::npos);
  CHECK(refused.find("Retry-After: ") != std::string::npos);
  CHECK(refused.find("too-many-streams") != std::string::npos);
  Conn other(s.port(), "127.0.0.2");  // another client still gets one
  other.send(get_request(path));
  CHECK(other.read_until("event: status").find("200 OK") != std::string::npos);
  Conn fourth(s.port(), "127.0.0.3");  // but not beyond the total
  fourth.send(get_request(path));
  CHECK(fourth.read_until("}").find("503 Service Unavailable") != std::string::npos);
  // Closing a stream frees its slot.
  ::close(a.fd);
  a.fd = -1;
  bool freed = false;
  for (int i = 0; i < 100 && !freed; ++i) {
    Conn again(s.port());
    again.send(get_request(path));
    freed = again.read_until("\r\n\r\n").find("200 OK") != std::string::npos;
    if (!freed) std::this_thread::sleep_for(milliseconds(50));
  }
  CHECK(freed);
  s.http().Delete(("/api/v1/jobs/" + id).c_str());
}

TEST_CASE("event streams: with 200 streams open, health and status polls answer within 1 s") {
  TestServer s([](auto& c) {
    c.workers = 1;
    c.max_streams = 300;
    c.max_streams_per_client = 300;
  });
  const std::string id = submit(s.http(), long_spec());
  wait_job(s.http(), id, [](const json& j) { return j["status"] == "running"; });
  std::vector<std::unique_ptr<Conn>> streams;
  for (int i = 0; i < 200; ++i) {
    streams.push_back(std::make_unique<Conn>(s.port()));
    streams.back()->send(get_request("/api/v1/jobs/" + id + "/events"));
  }
  int open = 0;
  for (auto& st : streams) open += st->read_until("event: ").find("200 OK") != std::string::npos;
  CHECK(open == 200);
  httplib::Client probe("127.0.0.1", s.port());
  probe.set_keep_alive(true);
  auto ms = time_probes(probe, {"/api/v1/health", "/api/v1/jobs/" + id}, 100);
  // A loose bound on purpose: it catches polls starved behind the streams (they
  // wait for a thread, seconds), not a latency target. The p99 target, 100 ms, is
  // the benchmark's (scripts/hostile_load.sh, docs/performance.md): a unit test
  // shares two cores with other tests and cannot hold it.
  MESSAGE("health and status p99 with 200 streams open: " << p99_ms(ms) << " ms");
  CHECK(p99_ms(ms) < 1000);
  s.http().Delete(("/api/v1/jobs/" + id).c_str());
}

TEST_CASE("event streams: a late stream gets the ring from the start, and Last-Event-ID resumes") {
  TestServer s([](auto& c) { c.workers = 1; });
  const std::string id = submit(s.http(), long_spec());
  wait_job(s.http(), id, [](const json& j) {
    return j["status"] == "running" && !j["progress"]["iterate"].is_null() &&
           j["progress"]["iterate"]["k"] >= 3;
  });
  const std::string path = "/api/v1/jobs/" + id + "/events";
  Conn late(s.port());
  late.send(get_request(path));
  std::string text = late.read_until("\"k\":2,");
  auto evs = events_of(text);
  REQUIRE(evs.size() >= 3);
  CHECK(evs[0].first == "status");
  CHECK(first_data(text)["progress"]["iterate"].is_null());  // as it was when the job started
  CHECK(evs[1].first == "states");                           // u_0's, before k = 0
  CHECK(evs[2].first == "iteration");
  CHECK(text.find("\"k\":0,") < text.find("\"k\":1,"));

  // Resuming after event 2: event 3 comes next, nothing before it.
  Conn resumed(s.port());
  resumed.send(get_request(path, "Last-Event-ID: 2\r\n"));
  auto again = events_of(resumed.read_until("id: 4"));
  REQUIRE(!again.empty());
  CHECK(again[0].second == 3);
  // An id the server never sent (or one past the ring) gets the current state.
  Conn future(s.port());
  future.send(get_request(path, "Last-Event-ID: 999999\r\n"));
  std::string now = future.read_until("event: iteration");
  REQUIRE(!events_of(now).empty());
  CHECK(events_of(now)[0].first == "status");
  CHECK(!first_data(now)["progress"]["iterate"].is_null());
  s.http().Delete(("/api/v1/jobs/" + id).c_str());
}

TEST_CASE("event streams: a finished job's reconnect gets what it missed, then done") {
  // Asked for 600 iterations, it stalls at k = 5 (line_search_stalled): the
  // ring holds every event, so a reconnect after the end replays them.
  TestServer s([](auto& c) { c.workers = 1; });
  const std::string blocker = submit(s.http(), long_spec());
  const std::string id = submit(
      s.http(),
      {{"preset", "fig4a"}, {"overrides", {{"horizon", 5}, {"solver", {{"iterations", 600}}}}}});
  Conn first(s.port());
  first.send(get_request("/api/v1/jobs/" + id + "/events"));
  std::string head = first.read_until("event: status");
  CHECK(events_of(head).at(0).first == "status");  // queued: its status
  s.http().Delete(("/api/v1/jobs/" + blocker).c_str());
  json done = wait_job(s.http(), id, is_finished, std::chrono::seconds(40));
  REQUIRE(done["status"] == "succeeded");
  // Finished: status 1, states 2, k = 0 at 3; Last-Event-ID 3 gets every
  // iteration after event 3, then done.
  const int done_k = done["summary"]["iterations_done"];
  REQUIRE(done_k + 3 < 512);
  Conn again(s.port());
  again.send(get_request("/api/v1/jobs/" + id + "/events", "Last-Event-ID: 3\r\n"));
  auto evs = events_of(again.read_until("event: done"));
  REQUIRE(evs.size() == std::size_t(done_k) + 1);  // k = 1..done_k, then done
  for (std::size_t i = 0; i + 1 < evs.size(); ++i) {
    CHECK(evs[i].first == "iteration");
    CHECK(evs[i].second == long(4 + i));
  }
  CHECK(evs.back().first == "done");
}

TEST_CASE("event streams: keep-alive comments at the configured interval, not faster") {
  TestServer s([](auto& c) {
    c.workers = 1;
    c.express_work = 0;  // the quick job must wait, quiet, behind the blocker
    c.sse_keepalive = 0.25;
  });
  const std::string blocker = submit(s.http(), long_spec());
  const std::string queued = submit(s.http(), quick_spec("fig4a", 2));  // quiet: waits
  Conn st(s.port());
  st.send(get_request("/api/v1/jobs/" + queued + "/events"));
  std::string text = st.read_until("never", milliseconds(1600));
  const int comments = count(text, ": keep-alive");
  MESSAGE(comments << " keep-alive comments in 1.6 s at 0.25 s");
  CHECK(comments >= 4);
  CHECK(comments <= 7);
  s.http().Delete(("/api/v1/jobs/" + blocker).c_str());
}

// ---------------------------------------------------------------- slow clients

TEST_CASE("slow clients: 100 trickling connections leave polls answered within 1 s, get 408") {
  TestServer s([](auto& c) { c.request_timeout = 6; });
  const std::string id = submit(s.http(), quick_spec("fig4a", 2));
  std::vector<std::unique_ptr<Conn>> slow;
  for (int i = 0; i < 100; ++i) {
    slow.push_back(std::make_unique<Conn>(s.port()));
    slow.back()->send("GET /api/v1/health HTTP/1.1\r\n");
  }
  std::atomic<bool> done{false};
  std::thread trickle([&] {
    for (int round = 0; !done; ++round) {
      for (auto& c : slow) c->send("X");
      for (int i = 0; i < 10 && !done; ++i) std::this_thread::sleep_for(milliseconds(40));
    }
  });
  const auto started = Clock::now();
  httplib::Client probe("127.0.0.1", s.port());
  probe.set_keep_alive(true);
  auto ms = time_probes(probe, {"/api/v1/health", "/api/v1/jobs/" + id}, 25);
  // As above: a second round when one hiccup spoiled the first.
  if (p99_ms(ms) >= 100) ms = time_probes(probe, {"/api/v1/health", "/api/v1/jobs/" + id}, 25);
  MESSAGE("health and status p99 with 100 trickling connections: " << p99_ms(ms) << " ms");
  // Loose on purpose, as above: starved polls wait seconds; the 100 ms target is
  // the benchmark's.
  CHECK(p99_ms(ms) < 1000);
  // The trickle stops well before the request deadline (6 s); then each
  // connection gets its 408 (bytes still arriving after the close would
  // make the kernel reset the connection and drop the answer unread).
  CHECK(Clock::now() - started < milliseconds(4000));
  done = true;
  trickle.join();
  int timed_out = 0;
  for (auto& c : slow) {
    const std::string got = c->read_until("}", milliseconds(8000));  // > the 6 s deadline
    timed_out += got.find("HTTP/1.1 408") != std::string::npos;
    if (got.find("HTTP/1.1 408") == std::string::npos)
      MESSAGE("not a 408: '" << got << "' closed " << c->closed);
  }
  CHECK(timed_out == 100);
}

TEST_CASE("connections: capped per client address, 503 beyond, and others still served") {
  TestServer s([](auto& c) {
    c.max_connections_per_client = 3;
    c.request_timeout = 5;
  });
  std::vector<std::unique_ptr<Conn>> held;
  for (int i = 0; i < 3; ++i) {
    held.push_back(std::make_unique<Conn>(s.port(), "127.0.0.5"));
    held.back()->send("GET /api/v1/health HTTP/1.1\r\n");  // an unfinished request holds it
  }
  std::this_thread::sleep_for(milliseconds(100));
  Conn fourth(s.port(), "127.0.0.5");
  std::string refused = fourth.read_until("}", milliseconds(2000));
  CHECK(refused.find("503 Service Unavailable") != std::string::npos);
  CHECK(refused.find("too-many-connections") != std::string::npos);
  auto h = s.http().Get("/api/v1/health");  // from 127.0.0.1
  REQUIRE(h);
  CHECK(h->status == 200);
}

// ---------------------------------------------------------------- protocol

TEST_CASE("protocol: pipelined requests are all answered, in order") {
  TestServer s;
  Conn c(s.port());
  c.send(get_request("/api/v1/health") + get_request("/api/v1/presets/fig4a") +
         get_request("/api/v1/health"));
  std::string text = c.read_until("never", milliseconds(1500));
  CHECK(count(text, "HTTP/1.1 200 OK") == 3);
  CHECK(text.find("\"fig4a\"") > text.find("\"uptime_s\""));
}

TEST_CASE("protocol: a client that pauses before reading gets the whole of a large answer") {
  // 6.8 MB of trajectory, more than the socket buffers hold while the client
  // waits: the server's writes find them full, wait, and go on where they were.
  TestServer s;
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  REQUIRE(fd >= 0);
  const int rcvbuf = 64 * 1024;
  ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  sockaddr_in dst{};
  dst.sin_family = AF_INET;
  dst.sin_port = htons(static_cast<uint16_t>(s.port()));
  ::inet_pton(AF_INET, "127.0.0.1", &dst.sin_addr);
  REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&dst), sizeof dst) == 0);
  const std::string body = R"({"preset":"fig3-v2","overrides":{"horizon":1000}})";
  const std::string req =
      "POST /api/v1/simulate HTTP/1.1\r\nHost: 127.0.0.1\r\n"
      "Content-Type: application/json\r\nContent-Length: " +
      std::to_string(body.size()) + "\r\n\r\n" + body;
  REQUIRE(::send(fd, req.data(), req.size(), MSG_NOSIGNAL) == ssize_t(req.size()));
  std::this_thread::sleep_for(milliseconds(1500));
  std::string got;
  std::size_t head = std::string::npos, length = 0;
  const auto until = Clock::now() + std::chrono::seconds(60);  // two loaded cores
  while (Clock::now() < until && (head == std::string::npos || got.size() < head + 4 + length)) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    char buf[16384];
    const auto n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    got.append(buf, std::size_t(n));
    if (head == std::string::npos && (head = got.find("\r\n\r\n")) != std::string::npos) {
      const auto at = got.find("Content-Length: ");
      REQUIRE(at < head);
      length = std::stoul(got.substr(at + 16));
    }
  }
  ::close(fd);
  REQUIRE(head != std::string::npos);
  CHECK(got.starts_with("HTTP/1.1 200"));
  CHECK(length > 6'000'000);
  REQUIRE_MESSAGE(got.size() == head + 4 + length, "the answer stopped after "
                                                       << got.size() - head - 4 << " of " << length
                                                       << " bytes");
  const json doc = json::parse(got.substr(head + 4));
  CHECK(doc.at("trajectory").at("x").size() == 100'001);
}

TEST_CASE("protocol: two different Content-Length headers are refused and the connection closed") {
  TestServer s;
  Conn c(s.port());
  c.send(
      "POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
      "Content-Length: 18\r\nContent-Length: 60\r\n\r\n{\"preset\":\"fig4a\"}" +
      get_request("/api/v1/health"));
  std::string text = c.read_until("never", milliseconds(1500));
  CHECK(text.rfind("HTTP/1.1 400 Bad Request", 0) == 0);
  CHECK(text.find("Content-Length") != std::string::npos);
  CHECK(count(text, "HTTP/1.1") == 1);  // nothing read past the ambiguous request
  CHECK(c.closed);
  Conn same(s.port());  // equal duplicates are one length
  const std::string body = R"({"game":{"A0":[4.5,4,3,3]}})";
  const std::string len = std::to_string(body.size());
  same.send(
      "POST /api/v1/regime HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
      "Content-Length: " +
      len + "\r\nContent-Length: " + len + "\r\n\r\n" + body);
  CHECK(same.read_until("\r\n").find("200 OK") != std::string::npos);
}

// A body on a method without one: httplib answers the request without
// reading it, and its bytes would be parsed as the next request (CL.0
// smuggling past a proxy's per-method rules).
TEST_CASE("protocol: a GET, HEAD or OPTIONS with a body is refused, closed, and creates no job") {
  TestServer s;
  const std::string job = quick_spec("fig4a", 2).dump();
  const std::string smuggled =
      "POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
      "Content-Length: " +
      std::to_string(job.size()) + "\r\n\r\n" + job;
  for (const char* method : {"GET", "HEAD", "OPTIONS"}) {
    CAPTURE(method);
    Conn c(s.port());
    c.send(std::string(method) + " /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: " +
           std::to_string(smuggled.size()) + "\r\n\r\n" + smuggled);
    const std::string text = c.read_until("never", milliseconds(1500));
    CHECK(text.rfind("HTTP/1.1 400 Bad Request", 0) == 0);
    CHECK(count(text, "HTTP/1.1 ") == 1);
    CHECK(text.find("Connection: close") != std::string::npos);
    CHECK(c.closed);
  }
  Conn chunked(s.port());  // the same with a chunked body
  chunked.send(
      "GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n\r\n" +
      (std::ostringstream() << std::hex << smuggled.size()).str() + "\r\n" + smuggled +
      "\r\n0\r\n\r\n");
  const std::string text = chunked.read_until("never", milliseconds(1500));
  CHECK(text.rfind("HTTP/1.1 400 Bad Request", 0) == 0);
  CHECK(count(text, "HTTP/1.1 ") == 1);
  CHECK(chunked.closed);
  json jobs = body_of(s.http().Get("/api/v1/jobs"));
  CHECK(jobs["jobs"].empty());
  Conn zero(s.port());  // an empty body is no body
  zero.send(get_request("/api/v1/health", "Content-Length: 0\r\n") + get_request("/api/v1/health"));
  CHECK(count(zero.read_until("never", milliseconds(1000)), "HTTP/1.1 200 OK") == 2);
}

TEST_CASE("protocol: every 400 is the connection's last answer") {
  TestServer s;
  {
    Conn c(s.port());  // malformed JSON, then a request that must not be answered
    const std::string bad = "{\"preset\": ";
    c.send(
        "POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        "Content-Length: " +
        std::to_string(bad.size()) + "\r\n\r\n" + bad + get_request("/api/v1/health"));
    const std::string text = c.read_until("never", milliseconds(1500));
    CHECK(text.rfind("HTTP/1.1 400 Bad Request", 0) == 0);
    CHECK(text.find("malformed-json") != std::string::npos);
    CHECK(text.find("Connection: close") != std::string::npos);
    CHECK(count(text, "HTTP/1.1 ") == 1);
    CHECK(c.closed);
  }
  {
    Conn c(s.port());  // a 400 decided before the route (the Host check)
    c.send("GET /api/v1/health HTTP/1.1\r\nHost: attacker.example\r\n\r\n" +
           get_request("/api/v1/health"));
    const std::string text = c.read_until("never", milliseconds(1500));
    CHECK(text.rfind("HTTP/1.1 400 Bad Request", 0) == 0);
    CHECK(count(text, "HTTP/1.1 ") == 1);
    CHECK(c.closed);
  }
  {
    Conn c(s.port());  // a 404 keeps the connection
    c.send(get_request("/api/v1/nothing") + get_request("/api/v1/health"));
    const std::string text = c.read_until("never", milliseconds(1000));
    CHECK(text.rfind("HTTP/1.1 404", 0) == 0);
    CHECK(count(text, "HTTP/1.1 200 OK") == 1);
  }
}

TEST_CASE("protocol: the number of header lines is bounded, and beyond it 431 and close") {
  TestServer s;
  auto headers = [](int n) {
    std::string h;
    for (int i = 0; i < n; ++i) h += "X-Filler-" + std::to_string(i) + ": x\r\n";
    return h;
  };
  Conn ok(s.port());  // Host plus 99 is the limit of 100
  ok.send(get_request("/api/v1/health", headers(99)));
  CHECK(ok.read_until("\r\n").rfind("HTTP/1.1 200 OK", 0) == 0);
  Conn over(s.port());
  over.send(get_request("/api/v1/health", headers(100)));
  std::string text = over.read_until("never", milliseconds(1500));
  CHECK(text.rfind("HTTP/1.1 431", 0) == 0);
  CHECK(text.find("more than 100 header lines") != std::string::npos);
  CHECK(over.closed);
  // A flood is refused while it arrives, not stored: the answer comes before
  // the client has sent it all (200,000 lines, 4 MB).
  Conn flood(s.port());
  std::thread sender([&] {
    flood.send("GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\n");
    const std::string block = headers(1000);
    for (int i = 0; i < 200; ++i) flood.send(block);
  });
  text = flood.read_until("}", milliseconds(5000));
  sender.join();
  CHECK(text.rfind("HTTP/1.1 431", 0) == 0);
  Conn line(s.port());  // and one line's length
  line.send(get_request("/api/v1/health", "X-Long: " + std::string(9000, 'a') + "\r\n"));
  CHECK(line.read_until("never", milliseconds(1500)).rfind("HTTP/1.1 431", 0) == 0);
}

TEST_CASE("protocol: obs-fold header lines are refused (RFC 9112 section 5.2)") {
  TestServer s;
  Conn c(s.port());
  c.send("GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Note: one\r\n  two\r\n\r\n" +
         get_request("/api/v1/health"));
  const std::string text = c.read_until("never", milliseconds(1500));
  CHECK(text.rfind("HTTP/1.1 400 Bad Request", 0) == 0);
  CHECK(text.find("obs-fold") != std::string::npos);
  CHECK(count(text, "HTTP/1.1 ") == 1);
  CHECK(c.closed);
}

TEST_CASE("protocol: a NUL, a CR or LF alone, or a malformed field in the head is refused") {
  TestServer s;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {std::string("X-Note: before\0after\r\n", 22), "NUL"},
      {"X-Note: a\rb\r\n", "CR not followed by LF"},
      {"X-Note: lf\n", "LF alone"},
      {"Content-Length : 5\r\n", "not 'name: value'"},
      {"no colon here\r\n", "not 'name: value'"},
      {"Content-Length: 5, 5\r\n", "is not a number"},
  };
  for (const auto& [line, why] : cases) {
    CAPTURE(why);
    Conn c(s.port());
    c.send(get_request("/api/v1/health", line) + get_request("/api/v1/health"));
    const std::string text = c.read_until("never", milliseconds(1500));
    CHECK(text.rfind("HTTP/1.1 400 Bad Request", 0) == 0);
    CHECK(text.find(why) != std::string::npos);
    CHECK(count(text, "HTTP/1.1 ") == 1);
    CHECK(c.closed);
  }
}

TEST_CASE("protocol: a declared Content-Length over the limit gets 413 at once, unread") {
  TestServer s;
  Conn c(s.port());
  const auto t0 = Clock::now();
  c.send(
      "POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
      "Content-Length: 1000000000\r\n\r\n{");
  const std::string text = c.read_until("}", milliseconds(5000));
  const auto took = std::chrono::duration<double>(Clock::now() - t0).count();
  CHECK(text.rfind("HTTP/1.1 413", 0) == 0);
  CHECK(text.find("1000000000 bytes") != std::string::npos);
  // At once, not after the request deadline (10 s) that waiting for the
  // body would take; 2 s allows for two loaded cores.
  CHECK_MESSAGE(took < 2.0, "413 after " << took << " s");
  c.read_until("never", milliseconds(1000));
  CHECK(c.closed);
}

TEST_CASE("protocol: answers of the connection layer carry the security headers") {
  TestServer s([](auto& c) {
    c.max_connections_per_client = 1;
    c.request_timeout = 1;
  });
  Conn held(s.port(), "127.0.0.6");
  held.send("GET /api/v1/health HTTP/1.1\r\n");  // unfinished: holds the one slot
  std::this_thread::sleep_for(milliseconds(100));
  Conn refused(s.port(), "127.0.0.6");
  const std::string busy = refused.read_until("}", milliseconds(2000));
  CHECK(busy.rfind("HTTP/1.1 503", 0) == 0);
  const std::string timed_out = held.read_until("}", milliseconds(4000));  // after the 1 s
  CHECK(timed_out.rfind("HTTP/1.1 408", 0) == 0);
  Conn framing(s.port());
  framing.send(get_request("/api/v1/health", "Content-Length: 3\r\n") + "abc");
  const std::string bad = framing.read_until("}", milliseconds(2000));
  CHECK(bad.rfind("HTTP/1.1 400", 0) == 0);
  for (const std::string* text : {&busy, &timed_out, &bad})
    for (const char* h : {"X-Content-Type-Options: nosniff", "X-Frame-Options: DENY",
                          "Content-Security-Policy: ", "Referrer-Policy: no-referrer"})
      CHECK_MESSAGE(text->find(h) != std::string::npos, h << " missing in " << *text);
}

TEST_CASE("protocol: the Bearer scheme is case-insensitive") {
  TestServer s([](auto& c) { c.api_token = "sesame"; });
  for (const char* scheme : {"Bearer", "bearer", "BEARER", "bEaReR"}) {
    auto r = s.http().Get("/api/v1/presets", {{"Authorization", std::string(scheme) + " sesame"}});
    REQUIRE(r);
    CHECK_MESSAGE(r->status == 200, scheme);
  }
  auto wrong = s.http().Get("/api/v1/presets", {{"Authorization", "bearer open"}});
  CHECK(wrong->status == 401);
  CHECK(wrong->get_header_value("WWW-Authenticate") == "Bearer");
  auto basic = s.http().Get("/api/v1/presets", {{"Authorization", "Basic sesame"}});
  CHECK(basic->status == 401);
}

TEST_CASE("protocol: during the shutdown grace new jobs get 503, not a refused connection") {
  TestServer s([](auto& c) { c.workers = 1; });
  const std::string id = submit(s.http(), long_spec());
  wait_job(s.http(), id, [](const json& j) { return j["status"] == "running"; });
  std::thread stopper([&] { s.stop(milliseconds(1500)); });
  std::this_thread::sleep_for(milliseconds(300));
  httplib::Client c("127.0.0.1", s.port());
  auto r = c.Post("/api/v1/jobs", quick_spec("fig4a", 2).dump(), "application/json");
  REQUIRE_MESSAGE(r, "no answer during the grace period: " << httplib::to_string(r.error()));
  CHECK(r->status == 503);
  CHECK(r->get_header_value("Retry-After") != "");
  auto h = c.Get("/api/v1/health");
  REQUIRE(h);
  CHECK(h->status == 503);
  CHECK(body_of(h)["status"] == "stopping");
  auto st = c.Get(("/api/v1/jobs/" + id).c_str());  // polls are still answered
  REQUIRE(st);
  CHECK(st->status == 200);
  stopper.join();
}

TEST_CASE("protocol: health's 503 while stopping says when to retry") {
  TestServer s([](auto& c) { c.workers = 1; });
  const std::string id = submit(s.http(), long_spec());
  wait_job(s.http(), id, [](const json& j) { return j["status"] == "running"; });
  std::thread stopper([&] { s.stop(milliseconds(1500)); });
  std::this_thread::sleep_for(milliseconds(300));
  httplib::Client c("127.0.0.1", s.port());
  auto h = c.Get("/api/v1/health");
  REQUIRE(h);
  CHECK(h->status == 503);
  CHECK(h->get_header_value("Retry-After") == "5");
  stopper.join();
}

// ---------------------------------------------------------------- static files

TEST_CASE("static files: real paths inside the static dir only, no packaging files") {
  TestServer s;
  namespace fs = std::filesystem;
  const fs::path st = s.root() / "static";
  fs::create_directories(st / "js");
  std::ofstream(st / "js" / "app.js") << "export const a = 1;\n";
  std::ofstream(st / "package.json") << "{}\n";
  std::ofstream(st / "package-lock.json") << "{}\n";
  std::ofstream(st / "node_modules" / "uplot" / "package.json") << "{}\n";
  std::ofstream(st / "node_modules" / "uplot" / "dist" / "uPlot.min.css") << "a{}\n";
  fs::create_symlink(s.root() / "secret.txt", st / "js" / "secret.js");
  fs::create_directory_symlink(s.root() / "data", st / "js" / "data");
  fs::create_symlink(st / "package.json", st / "js" / "pkg.js");
  auto& c = s.http();
  auto get = [&](const char* p) {
    auto r = c.Get(p);
    REQUIRE(r);
    return r;
  };
  auto index = get("/");
  CHECK(index->status == 200);
  CHECK(index->get_header_value("Content-Type") == "text/html; charset=utf-8");
  CHECK(get("/js/app.js")->get_header_value("Content-Type") == "text/javascript; charset=utf-8");
  CHECK(get("/node_modules/uplot/dist/uPlot.iife.min.js")->status == 200);
  CHECK(get("/node_modules/uplot/dist/uPlot.min.css")->status == 200);
  for (const char* p : {"/js/secret.js", "/js/data/otoc.db", "/js/pkg.js", "/package.json",
                        "/package-lock.json", "/node_modules/uplot/package.json", "/../secret.txt",
                        "/js/../package.json", "/.git/config"}) {
    auto r = get(p);
    CHECK_MESSAGE(r->status == 404, p);
    CHECK_MESSAGE(r->body.find("not for the web") == std::string::npos, p);
  }
  auto nul = get("/js/app.js%00.html");
  CHECK(nul->status == 400);
  CHECK(nul->get_header_value("Content-Type") == "application/problem+json");
  CHECK(get("/js/app.js%0a")->status == 400);
  // The same headers on every answer: a file, the API, an error.
  for (const char* p : {"/", "/api/v1/health", "/nothing-here"}) {
    auto r = get(p);
    CAPTURE(p);
    CHECK(r->get_header_value("X-Content-Type-Options") == "nosniff");
    CHECK(r->get_header_value("Content-Security-Policy") ==
          "default-src 'self'; img-src 'self' data:; frame-ancestors 'none'");
    CHECK(r->get_header_value("X-Frame-Options") == "DENY");
    CHECK(r->get_header_value("Referrer-Policy") == "no-referrer");
  }
}

TEST_CASE("Host: without a token only this server's names (DNS rebinding)") {
  TestServer s([](auto& c) { c.allowed_hosts = {"otoc.internal"}; });
  auto host = [&](const std::string& h) {
    auto r = s.http().Get("/api/v1/presets", {{"Host", h}});
    REQUIRE(r);
    return r->status;
  };
  CHECK(host("127.0.0.1:" + std::to_string(s.port())) == 200);
  CHECK(host("localhost:" + std::to_string(s.port())) == 200);
  CHECK(host("[::1]:8080") == 200);
  CHECK(host("otoc.internal") == 200);
  CHECK(host("OTOC.internal:80") == 200);
  CHECK(host("attacker.example:" + std::to_string(s.port())) == 400);
  CHECK(host("localhost.attacker.example") == 400);
  auto page = s.http().Get("/", {{"Host", "attacker.example"}});
  CHECK(page->status == 400);
  TestServer t([](auto& c) { c.api_token = "t"; });  // the token protects it instead
  auto r = t.http().Get("/api/v1/presets",
                        {{"Host", "attacker.example"}, {"Authorization", "Bearer t"}});
  CHECK(r->status == 200);
}

// ---------------------------------------------------------------- contract

TEST_CASE("contract: exclude keeps J, theta and status, and a job cancelled while queued") {
  TestServer s([](auto& c) {
    c.workers = 1;
    c.express_work = 0;  // else the express worker may start the short job before the DELETE
  });
  const std::string blocker = submit(s.http(), long_spec());
  const std::string queued = submit(s.http(), quick_spec("fig4a", 2));
  auto del = s.http().Delete(("/api/v1/jobs/" + queued).c_str());
  REQUIRE(del->status == 200);
  auto r = s.http().Get(("/api/v1/jobs/" + queued + "/result").c_str());
  REQUIRE(r);
  CHECK(r->status == 409);
  CHECK(body_of(r)["detail"].get<std::string>().find("cancelled before it ran") !=
        std::string::npos);
  CHECK(body_of(r)["job_status"] == "cancelled");
  s.http().Delete(("/api/v1/jobs/" + blocker).c_str());
  const std::string done = submit(s.http(), quick_spec("fig4a", 2));
  wait_job(s.http(), done, is_finished);
  for (const char* ex : {"J", "theta", "status", "history,J"}) {
    auto e = s.http().Get(("/api/v1/jobs/" + done + "/result?exclude=" + ex).c_str());
    CHECK_MESSAGE(e->status == 400, ex);
  }
  auto ok = body_of(s.http().Get(("/api/v1/jobs/" + done + "/result?exclude=history").c_str()));
  CHECK(ok.contains("J"));
  CHECK(!ok.contains("history"));
}

TEST_CASE("contract: job ids sort by creation and cannot be guessed from a neighbour") {
  std::vector<std::string> ids;
  for (int i = 0; i < 5000; ++i) ids.push_back(otoc::server::new_job_id());
  auto low60 = [](const std::string& id) {  // the last 12 digits
    std::uint64_t v = 0;
    const std::string alphabet = "0123456789ABCDEFGHJKMNPQRSTVWXYZ";
    for (char ch : id.substr(14)) v = (v << 5) | alphabet.find(ch);
    return v;
  };
  int close_neighbours = 0;
  for (std::size_t i = 1; i < ids.size(); ++i) {
    REQUIRE(ids[i - 1] < ids[i]);
    // Within one millisecond the random part grows by a random 64-bit step.
    if (ids[i].substr(0, 14) == ids[i - 1].substr(0, 14))
      close_neighbours += low60(ids[i]) - low60(ids[i - 1]) < (std::uint64_t(1) << 32);
  }
  CHECK(close_neighbours == 0);
  CHECK(std::set<std::string>(ids.begin(), ids.end()).size() == ids.size());
}

TEST_CASE("contract: health has the version, /simulate's limit names the CLI, and OpenAPI") {
  TestServer s;
  json health = body_of(s.http().Get("/api/v1/health"));
  CHECK(health["version"].is_string());
  CHECK(!health["version"].get<std::string>().empty());
  auto sim = post_json(s.http(), "/api/v1/simulate",
                       {{"preset", "fig3-otoc"}, {"overrides", {{"horizon", 5000}}}});
  CHECK(sim->status == 422);
  CAPTURE(sim->body);
  CHECK(sim->body.find("otoc simulate") != std::string::npos);
  CHECK(sim->body.find("as a job") == std::string::npos);
  json doc = body_of(s.http().Get("/api/v1/openapi.json"));
  const std::string text = doc.dump();
  for (const char* h : {"Retry-After", "Idempotent-Replayed", "WWW-Authenticate"})
    CHECK_MESSAGE(doc["components"]["headers"].contains(h), h);
  for (const char* path : {"/simulate", "/regime", "/jobs"}) {
    const json& post = doc["paths"][path]["post"]["responses"];
    CHECK_MESSAGE(post.contains("411"), path);
    CHECK_MESSAGE(post.contains("405"), path);
    CHECK_MESSAGE(post.contains("414"), path);
  }
  CHECK(doc["paths"]["/jobs/{id}/events"]["get"]["responses"].contains("503"));
}

TEST_CASE("event streams: job and sweep streams share the caps") {
  TestServer s([](auto& c) {
    c.workers = 1;
    c.max_streams_per_client = 1;
  });
  const std::string id = submit(s.http(), long_spec());
  auto sweep = post_json(
      s.http(), "/api/v1/sweeps",
      {{"base", quick_spec("fig4a", 1)}, {"axes", {{{"path", "/game/theta"}, {"values", {0.5}}}}}});
  REQUIRE(sweep->status == 202);
  const std::string sweep_id = body_of(sweep)["id"];
  Conn job_stream(s.port());
  job_stream.send(get_request("/api/v1/jobs/" + id + "/events"));
  CHECK(job_stream.read_until("event: status").find("200 OK") != std::string::npos);
  Conn sweep_stream(s.port());
  sweep_stream.send(get_request("/api/v1/sweeps/" + sweep_id + "/events"));
  std::string refused = sweep_stream.read_until("}");
  CHECK(refused.find("503 Service Unavailable") != std::string::npos);
  CHECK(refused.find("too-many-streams") != std::string::npos);
  Conn other(s.port(), "127.0.0.2");
  other.send(get_request("/api/v1/sweeps/" + sweep_id + "/events"));
  CHECK(other.read_until("\r\n").find("200 OK") != std::string::npos);
  s.http().Delete(("/api/v1/jobs/" + id).c_str());
}

TEST_CASE("connections: clients at their own caps leave the last quarter to the others") {
  // 64 in all, 60 per client: one address alone may not take the last 16.
  TestServer s([](auto& c) {
    c.max_connections = 64;
    c.max_connections_per_client = 60;
    c.request_timeout = 10;
  });
  std::vector<std::unique_ptr<Conn>> held;
  for (int i = 0; i < 48; ++i) {
    held.push_back(std::make_unique<Conn>(s.port(), "127.0.0.5"));
    held.back()->send("GET /api/v1/health HTTP/1.1\r\n");  // an unfinished request holds it
  }
  std::this_thread::sleep_for(milliseconds(200));
  Conn over(s.port(), "127.0.0.5");
  const std::string refused = over.read_until("}", milliseconds(2000));
  CHECK(refused.find("503 Service Unavailable") != std::string::npos);
  CHECK(refused.find("kept for clients with fewer") != std::string::npos);
  CHECK(refused.find("X-Content-Type-Options: nosniff") != std::string::npos);
  // Another client still gets in, a few connections' worth.
  std::vector<std::unique_ptr<Conn>> others;
  for (int i = 0; i < 3; ++i) {
    others.push_back(std::make_unique<Conn>(s.port(), "127.0.0.6"));
    others.back()->send("GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
    CHECK(others.back()->read_until("}", milliseconds(3000)).find("200 OK") != std::string::npos);
  }
}

// ---------------------------------------------------------------- heavy reads

namespace {

// A keep = "summary" sweep of one point that takes a second or more to
// solve (again, on each read of its result), on a quiet machine too (about
// 1.1 s at dt 0.02; at dt 0.1 it took 0.24 s, inside the 0.4 s the reads
// below allow): the sweep, finished.
std::string slow_summary_sweep(TestServer& s) {
  const json doc = {
      {"base",
       {{"preset", "fig2a"},
        {"overrides", {{"horizon", 3000}, {"solver", {{"iterations", 40}, {"dt", 0.02}}}}}}},
      {"axes", {{{"path", "/solver/iterations"}, {"values", {40}}}}}};
  const auto id = body_of(post_json(s.http(), "/api/v1/sweeps", doc))["id"].get<std::string>();
  const auto deadline = Clock::now() + std::chrono::seconds(60);
  while (body_of(s.http().Get(("/api/v1/sweeps/" + id).c_str()))["status"] != "succeeded") {
    REQUIRE_MESSAGE(Clock::now() < deadline, "the sweep did not finish in 60 s");
    std::this_thread::sleep_for(milliseconds(50));
  }
  return id;
}

}  // namespace

TEST_CASE("heavy reads: beyond --max-heavy-reads a recomputed point is a 503 with Retry-After") {
  TestServer s([](auto& c) {
    c.max_heavy_reads = 1;
    c.workers = 1;
  });
  const std::string path = "/api/v1/sweeps/" + slow_summary_sweep(s) + "/points/0/result";
  std::atomic<int> first_status{0};
  std::thread first([&] {
    httplib::Client c("127.0.0.1", s.port());
    c.set_read_timeout(60);
    auto r = c.Get(path.c_str());
    first_status = r ? r->status : -1;
  });
  std::this_thread::sleep_for(milliseconds(300));  // the first read is solving
  auto second = s.http().Get(path.c_str());
  first.join();
  REQUIRE(second);
  CHECK(second->status == 503);
  CHECK(second->get_header_value("Retry-After") == "1");
  CHECK(second->body.find("too-many-reads") != std::string::npos);
  CHECK(second->get_header_value("X-Content-Type-Options") == "nosniff");
  CHECK(first_status == 200);
  // Its slot is given back: the next read is served.
  auto third = s.http().Get(path.c_str());
  REQUIRE(third);
  CHECK(third->status == 200);
  CHECK(json::parse(third->body)["J"].is_number());
}

TEST_CASE("heavy reads: a recomputed point stops when its client goes") {
  TestServer s([](auto& c) {
    c.max_heavy_reads = 1;
    c.workers = 1;
  });
  const std::string path = "/api/v1/sweeps/" + slow_summary_sweep(s) + "/points/0/result";
  const auto t0 = Clock::now();
  {
    httplib::Client gone("127.0.0.1", s.port());
    gone.set_read_timeout(0, 400'000);  // hangs up after 0.4 s
    auto r = gone.Get(path.c_str());
    CHECK(!r);
  }
  // A solve left running would hold the only slot for its seconds (the
  // sweep's point took that long), so this read would be refused.
  std::this_thread::sleep_for(milliseconds(400));
  auto next = s.http().Get(path.c_str());
  REQUIRE(next);
  CHECK_MESSAGE(next->status == 200, "still busy "
                                         << std::chrono::duration<double>(Clock::now() - t0).count()
                                         << " s after the first client went");
}

namespace {

// A line of /proc/PID/status in bytes (VmRSS, VmHWM: its peak since the last reset).
double status_bytes(pid_t pid, const std::string& key) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind(key + ":", 0) == 0) return std::stod(line.substr(key.size() + 1)) * 1024;
  FAIL("no " << key << " in /proc/" << pid << "/status");
  return 0;
}

}  // namespace

TEST_CASE("heavy reads: GET /jobs?include=spec streams a page of large specs, one at a time") {
  TempDir dir;
  ServerProcess p(
      {"--port", "0", "--data-dir", (dir.path / "data").string(), "--static-dir", dir.path.string(),
       "--log-level", "warn", "--workers", "1", "--express-work", "0"},
      dir.path / "server.log");
  auto c = p.client();
  c->set_read_timeout(120);
  // The one worker busy, so that the large jobs stay queued until cancelled:
  // stored, never solved.
  const std::string blocker = submit(*c, long_spec());
  wait_job(*c, blocker, [](const json& j) { return j["status"] == "running"; });
  // fig4a at dt 2e-4 with one guessed value per interval: 250,000 values,
  // about 1 MB of spec each, stored as solved.
  const int jobs = 40;
  const json large = {
      {"preset", "fig4a"},
      {"overrides",
       {{"solver",
         {{"dt", 2e-4},
          {"initial_guess",
           {{"type", "values"}, {"values", std::vector<double>(250'000, 0.5)}}}}}}}};
  std::vector<std::string> ids;
  for (int i = 0; i < jobs; ++i) ids.push_back(submit(*c, large));
  for (const auto& id : ids) c->Delete(("/api/v1/jobs/" + id).c_str());
  c->Delete(("/api/v1/jobs/" + blocker).c_str());
  wait_job(*c, blocker, is_finished, std::chrono::seconds(60));
  const double spec_bytes =
      double(c->Get(("/api/v1/jobs/" + ids[0] + "/spec").c_str())->body.size());
  REQUIRE(spec_bytes > 9e5);

  // The server's peak from here, against what it holds now.
  const pid_t pid = p.server_pid();
  const double before = status_bytes(pid, "VmRSS");
  { std::ofstream("/proc/" + std::to_string(pid) + "/clear_refs") << "5"; }
  REQUIRE(status_bytes(pid, "VmHWM") < before + 1e6);  // the peak was reset
  auto r = c->Get("/api/v1/jobs?limit=1000&include=spec");
  const double peak = status_bytes(pid, "VmHWM") - before;
  REQUIRE(r);
  REQUIRE(r->status == 200);
  const json page = json::parse(r->body);
  MESSAGE("a page of " << page["jobs"].size() << " jobs, " << double(r->body.size()) / 1e6
                       << " MB: the server's peak grew by " << peak / 1e6 << " MB (one spec "
                       << spec_bytes / 1e6 << " MB)");
  REQUIRE(page["jobs"].size() == std::size_t(jobs + 1));
  CHECK(page["next_cursor"].is_null());
  // Each job with its spec as GET /jobs/{id}/spec has it, newest first.
  CHECK(page["jobs"][0]["id"] == ids.back());
  CHECK(page["jobs"][0]["status"] == "cancelled");
  CHECK(page["jobs"][0]["spec"] ==
        json::parse(c->Get(("/api/v1/jobs/" + ids.back() + "/spec").c_str())->body));
  CHECK(page["jobs"][jobs]["spec"]["horizon"] == 3000);
  // Built whole, the page took its rows, its specs parsed and its text at
  // once (60 MB here); streamed, the rows of a scan (8) and one spec.
  CHECK(peak < 16 * spec_bytes);
}

TEST_CASE("heavy reads: a read is admitted against what running solves hold, one account") {
  const auto estimate = [](const json& body) {
    return otoc::estimate_cost(
               otoc::codec::parse_problem(otoc::codec::expand_preset(body, "solve")), 1)
        .peak_bytes;
  };
  const json small = quick_spec("fig4a", 2);
  const double solve = estimate(long_spec()), read = estimate(small);
  // Room for the long job's solve, or for the small job's result recomputed,
  // but not for both at once.
  TestServer s([&](auto& c) {
    c.workers = 1;
    c.express_work = 0;
    c.max_request_memory = solve + read / 2;
  });
  const std::string done = submit(s.http(), small);
  REQUIRE(wait_job(s.http(), done, is_finished)["status"] == "succeeded");
  const std::string path = "/api/v1/jobs/" + done + "/result";
  CHECK(s.http().Get(path.c_str())->status == 200);  // alone

  const std::string running = submit(s.http(), long_spec());
  // Solving: past its claim, which holds its memory.
  wait_job(s.http(), running, [](const json& j) {
    return j.value("progress", json::object()).value("iterate", json()).is_object();
  });
  auto refused = s.http().Get(path.c_str());
  REQUIRE(refused);
  MESSAGE("the long job's solve holds " << solve / 1e6 << " MB, the read would take " << read / 1e6
                                        << " MB, the budget is " << (solve + read / 2) / 1e6
                                        << " MB");
  CHECK(refused->status == 503);
  CHECK(refused->get_header_value("Retry-After") == "1");
  CHECK(refused->body.find("too-many-reads") != std::string::npos);

  // The solve's hold is given back when it ends.
  s.http().Delete(("/api/v1/jobs/" + running).c_str());
  wait_job(s.http(), running, is_finished, std::chrono::seconds(60));
  CHECK(s.http().Get(path.c_str())->status == 200);
}
