#include "otoc/server/app.hpp"

#include <arpa/inet.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <thread>

#include <httplib.h>
#include <spdlog/spdlog.h>

#include "api_paths.hpp"
#include "controllers.hpp"
#include "errors.hpp"
#include "http_server.hpp"
#include "jobs.hpp"
#include "local_engine.hpp"
#include "metrics.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/codec/json_text.hpp"
#include "pg_engine.hpp"
#include "router.hpp"
#include "sqlite_store.hpp"
#include "static_files.hpp"
#include "worker_pool.hpp"

namespace otoc::server {

using nlohmann::json;

namespace {

constexpr std::size_t kMaxBody = 1 << 20;  // 1 MiB

// The reason phrases of httplib's status lines, so that a problem's title
// and its status line agree.
const char* reason(int status) {
  switch (status) {
    case 400: return "Bad Request";
    case 401: return "Unauthorized";
    case 403: return "Forbidden";
    case 404: return "Not Found";
    case 405: return "Method Not Allowed";
    case 408: return "Request Timeout";
    case 409: return "Conflict";
    case 411: return "Length Required";
    case 413: return "Payload Too Large";
    case 414: return "URI Too Long";
    case 415: return "Unsupported Media Type";
    case 416: return "Range Not Satisfiable";
    case 431: return "Request Header Fields Too Large";
    case 422: return "Unprocessable Entity";
    case 503: return "Service Unavailable";
    default: return status >= 500 ? "Internal Server Error" : "Error";
  }
}

std::string slug(const std::string& title) {
  std::string s;
  for (char ch : title)
    s += ch == ' ' ? '-' : static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return s;
}

void send_problem(httplib::Response& res, const httplib::Request& req, int status,
                  const std::string& type_slug, const std::string& title, const std::string& detail,
                  const json& extra = json::object()) {
  json body = {{"type", "urn:otoc:problem:" + type_slug},
               {"title", title},
               {"status", status},
               {"detail", detail},
               {"instance", req.path}};
  body.update(extra);
  res.status = status;
  res.set_content(dump(body), "application/problem+json");
}

// Runs over the whole secret whatever the guess, so the time taken does not
// reveal how long a matching prefix was.
bool same_secret(const std::string& given, const std::string& secret) {
  unsigned char diff = given.size() == secret.size() ? 0 : 1;
  for (std::size_t i = 0; i < secret.size(); ++i)
    diff |= static_cast<unsigned char>((i < given.size() ? given[i] : '\0') ^ secret[i]);
  return diff == 0;
}

thread_local std::chrono::steady_clock::time_point request_start{};

bool is_api_path(const std::string& path) {
  return std::string_view(path).starts_with(kApiPrefix) &&
         (path.size() == kApiPrefix.size() || path[kApiPrefix.size()] == '/');
}

// Removes "br" from Accept-Encoding (see the pre-routing handler).
void withhold_brotli(httplib::Request& req) {
  auto it = req.headers.find("Accept-Encoding");
  if (it == req.headers.end() || it->second.find("br") == std::string::npos) return;
  std::string kept, token;
  std::istringstream offers(it->second);
  while (std::getline(offers, token, ',')) {
    const auto first = token.find_first_not_of(" \t");
    if (first == std::string::npos) continue;
    token = token.substr(first);
    if (token.substr(0, token.find_first_of(" \t;")) == "br") continue;
    kept += (kept.empty() ? "" : ", ") + token;
  }
  it->second = kept;
}

// (The connection layer has refused a chunked body and a body on a method
// without one.)
bool has_body(const httplib::Request& req) {
  auto len = req.get_header_value("Content-Length");
  return !len.empty() && len != "0";
}

bool ieq_prefix(const std::string& s, const std::string& prefix) {
  if (s.size() < prefix.size()) return false;
  for (std::size_t i = 0; i < prefix.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(s[i])) != prefix[i]) return false;
  return true;
}

// The host name of a Host header ("[::1]:8080" -> "::1", "Example:80" -> "example").
std::string host_name(const std::string& host) {
  std::string h;
  if (!host.empty() && host.front() == '[') {
    h = host.substr(1,
                    host.find(']') == std::string::npos ? std::string::npos : host.find(']') - 1);
  } else {
    h = host.substr(0, host.rfind(':'));
  }
  for (auto& ch : h) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  while (!h.empty() && h.back() == '.') h.pop_back();
  return h;
}

bool ip_literal(const std::string& name) {
  unsigned char buf[sizeof(in6_addr)];
  return inet_pton(AF_INET, name.c_str(), buf) == 1 || inet_pton(AF_INET6, name.c_str(), buf) == 1;
}

// The budgets a job and a sweep's point are admitted by; a solve's threads
// are its worker's share of the machine, its memory held in `memory`.
Budget server_budget(const Config& c, HeavyReads& memory) {
  return {c.max_work, c.max_request_memory, c.max_keep_bytes, thread_share(c.workers),
          [&memory](double bytes) { return memory.hold(bytes); }};
}

// This host's name and this process's id: a node id unique among processes.
std::string default_node_id() {
  char host[256] = {0};
  if (::gethostname(host, sizeof host - 1) != 0 || !host[0])
    std::snprintf(host, sizeof host, "node");
  return std::string(host) + "-" + std::to_string(::getpid());
}

// The engine the configuration asks for: one node over SQLite, or a node of
// many on PostgreSQL (--database-url).
std::unique_ptr<Engine> open_engine(const Config& c) {
  NodeOptions o;
  o.role = c.role;
  o.workers = c.database_url.empty() || c.role != "api" ? c.workers : 0;  // api: the API only
  o.max_attempts = c.max_attempts;
  o.queue_size = static_cast<std::size_t>(c.queue_size);
  o.max_queued_points = static_cast<std::size_t>(c.max_queued_points);
  o.retention = {c.retention_count, c.retention_age};
  if (c.database_url.empty()) {
    o.node_id = "local";
    return open_local_engine(open_sqlite_store(c.data_dir), std::move(o));
  }
  o.node_id = c.node_id.empty() ? default_node_id() : c.node_id;
  o.lease_seconds = c.lease_seconds;
  return open_pg_engine(c.database_url, std::move(o));
}

}  // namespace

struct App::Impl {
  Config config;
  Metrics metrics;
  std::unique_ptr<Engine> engine;
  HeavyReads memory;  // what running solves and heavy reads hold
  JobService jobs;
  SweepService sweeps;
  WorkerPool pool;  // jobs first, then sweep points
  Api api;
  Router router;
  HttpServer http;
  StaticFiles statics;
  std::atomic<bool> stopping{false};
  int port = -1;
  std::atomic<bool> listen_done{false};
  std::once_flag shut_once;

  explicit Impl(Config c)
      : config(std::move(c)),
        engine(open_engine(config)),
        memory(config.max_heavy_reads, config.max_request_memory),
        jobs(*engine, metrics, {server_budget(config, memory), config.express_work}),
        sweeps(*engine, metrics, {server_budget(config, memory)}),
        pool(*engine, {&jobs, &sweeps},
             {engine->node().workers, config.express_work > 0,
              std::chrono::milliseconds(static_cast<std::int64_t>(config.job_timeout * 1000))}),
        api(jobs, sweeps, *engine, metrics, config, memory),
        http(ConnectionLimits{
            config.http_threads, config.max_connections, config.max_connections_per_client,
            std::chrono::milliseconds(static_cast<long>(config.request_timeout * 1000))}),
        statics(config.static_dir) {
    api.register_routes(router);
    configure_http();
    engine->start();  // recovers what the store holds
    pool.start();
  }

  void configure_http() {
    http.set_payload_max_length(kMaxBody);
    // Small responses go out in two writes (headers, body); without NODELAY
    // Nagle's algorithm holds the second for the peer's delayed ACK.
    http.set_tcp_nodelay(true);
    // httplib's default adds SO_REUSEPORT, which lets a second server bind
    // the same port and silently take half the connections.
    http.set_socket_options([](socket_t sock) {
      int yes = 1;
      ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    });
    http.set_keep_alive_max_count(1'000'000);
    // An idle keep-alive connection holds its thread until this runs out, and
    // httplib's shutdown waits for every thread: short keeps SIGTERM prompt.
    http.set_keep_alive_timeout(1);
    http.set_read_timeout(10);
    http.set_write_timeout(10);

    // On every answer, the API's and the dashboard's alike.
    httplib::Headers headers = {
        {"X-Content-Type-Options", "nosniff"},
        {"Content-Security-Policy",
         "default-src 'self'; img-src 'self' data:; frame-ancestors 'none'"},
        {"X-Frame-Options", "DENY"},
        {"Referrer-Policy", "no-referrer"}};
    if (!config.cors_origin.empty()) {
      headers.emplace("Access-Control-Allow-Origin", config.cors_origin);
      headers.emplace("Access-Control-Expose-Headers",
                      "Location, Retry-After, Idempotent-Replayed");
      headers.emplace("Vary", "Origin");
    }
    http.set_headers_of_every_answer(std::move(headers));

    if (!statics.available())
      spdlog::warn("static directory '{}' not found; / serves nothing", config.static_dir);

    auto api_handler = [this](const httplib::Request& req, httplib::Response& res) {
      dispatch(req, res);
    };
    const std::string pattern = std::string(kApiPrefix) + "(/.*)?";
    http.Get(pattern, api_handler);
    http.Post(pattern, api_handler);
    http.Delete(pattern, api_handler);
    http.Put(pattern, api_handler);
    http.Patch(pattern, api_handler);
    http.Options(pattern, api_handler);

    http.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      request_start = std::chrono::steady_clock::now();
      // httplib prefers brotli whenever a client offers it, and at its fixed
      // quality brotli takes seconds for a megabyte of trajectory JSON
      // (fig3-v2's 2 MB simulation: 4.5 s, against 0.19 s for gzip), so the
      // offer is withdrawn before httplib chooses. The request is httplib's
      // own non-const object, handed to us by const reference.
      withhold_brotli(const_cast<httplib::Request&>(req));
      if (!host_allowed(req)) {
        send_problem(res, req, 400, "host-not-allowed", "Bad Request",
                     "Host '" + req.get_header_value("Host") +
                         "' is not this server's name; see --allowed-hosts");
        return httplib::Server::HandlerResponse::Handled;
      }
      // API calls without a body are answered here, before httplib stats a
      // static file of that name and runs its regex routes: this is the
      // polling fast path. Calls with a body need httplib to read it first.
      if (is_api_path(req.path) && !has_body(req)) {
        dispatch(req, res);
        return httplib::Server::HandlerResponse::Handled;
      }
      if (!is_api_path(req.path) && (req.method == "GET" || req.method == "HEAD")) {
        statics.serve(req, res);
        return httplib::Server::HandlerResponse::Handled;
      }
      return httplib::Server::HandlerResponse::Unhandled;
    });
    http.set_exception_handler([](const httplib::Request& req, httplib::Response& res,
                                  std::exception_ptr ep) { map_exception(req, res, ep); });
    // Statuses httplib decides itself (unknown route, 413, bad request line)
    // arrive here with an empty body; give them the same problem shape.
    const double config_request_timeout = config.request_timeout;
    http.set_error_handler(httplib::Server::HandlerWithResponse(
        [config_request_timeout](const httplib::Request& req, httplib::Response& res) {
          // A 400 leaves the client and the server unsure where the next
          // request starts, so it is the connection's last answer; so is a
          // head the connection layer refused.
          const Refusal* refused = HttpServer::refusal();
          if (res.status == 400 || refused) {
            res.set_header("Connection", "close");
            HttpServer::close_after_response();
          }
          if (refused) {
            send_problem(res, req, refused->status, slug(reason(refused->status)),
                         reason(refused->status), refused->detail);
            return httplib::Server::HandlerResponse::Handled;
          }
          if (HttpServer::request_timed_out()) {
            res.status = 408;
            send_problem(res, req, 408, "request-timeout", reason(408),
                         "the request's headers and body did not arrive within " +
                             std::to_string(config_request_timeout) + " s");
            return httplib::Server::HandlerResponse::Handled;
          }
          if (!res.body.empty() || res.is_chunked_content_provider_)
            return httplib::Server::HandlerResponse::Unhandled;
          std::string detail =
              res.status == 404 ? "nothing at " + req.path : "the request could not be processed";
          send_problem(res, req, res.status, slug(reason(res.status)), reason(res.status), detail);
          return httplib::Server::HandlerResponse::Handled;
        }));
    http.set_logger([this](const httplib::Request& req, const httplib::Response& res) {
      double ms = request_start.time_since_epoch().count() == 0
                      ? 0.0
                      : std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() -
                                                                  request_start)
                            .count();
      request_start = {};
      metrics.request(res.status);
      spdlog::info("{} {} {} {:.2f} ms", req.method, req.path, res.status, ms);
    });
  }

  // Without a token, a page of any site could reach the server through a
  // name that resolves to it (DNS rebinding): such a page's requests carry
  // its own name in Host. IP literals cannot be rebound.
  bool host_allowed(const httplib::Request& req) const {
    if (!config.api_token.empty()) return true;
    auto it = req.headers.find("Host");
    if (it == req.headers.end()) return true;  // HTTP/1.0; no browser sends that
    const std::string name = host_name(it->second);
    if (name == "localhost" || ip_literal(name) || name == host_name(config.host + ":"))
      return true;
    for (const auto& allowed : config.allowed_hosts)
      if (allowed == "*" || allowed == name) return true;
    return false;
  }

  void dispatch(const httplib::Request& req, httplib::Response& res) {
    std::string rest = req.path.substr(kApiPrefix.size());
    if (req.method == "OPTIONS") {  // CORS preflight; no token needed
      auto allow = router.allowed(rest);
      if (allow.empty()) throw not_found("no route " + req.path);
      res.set_header("Allow", allow + ", OPTIONS");
      if (!config.cors_origin.empty()) {
        res.set_header("Access-Control-Allow-Methods", allow + ", OPTIONS");
        res.set_header("Access-Control-Allow-Headers",
                       "Authorization, Content-Type, Idempotency-Key");
        res.set_header("Access-Control-Max-Age", "600");
      }
      res.status = 204;
      return;
    }
    auto match = router.match(req.method, rest);
    if (!config.api_token.empty() && !match.route->public_route) {
      // The scheme is case-insensitive (RFC 9110 section 11.1), then one or more spaces.
      auto auth = req.get_header_value("Authorization");
      if (!ieq_prefix(auth, "bearer "))
        throw unauthorized("this server needs Authorization: Bearer <token>");
      const auto start = auth.find_first_not_of(' ', 7);
      if (!same_secret(start == std::string::npos ? "" : auth.substr(start), config.api_token))
        throw unauthorized("the bearer token is not valid");
    }
    RequestContext ctx{req, res, std::move(match.params)};
    match.route->handler(ctx);
  }

  // The one place where errors become HTTP answers.
  static void map_exception(const httplib::Request& req, httplib::Response& res,
                            std::exception_ptr ep) {
    try {
      std::rethrow_exception(ep);
    } catch (const HttpError& e) {
      for (const auto& [k, v] : e.headers) res.set_header(k, v);
      send_problem(res, req, e.status(), e.slug(), e.title(), e.what(), e.extra);
    } catch (const StoreUnavailable& e) {
      // The database is restarting or the connection is lost: worth a retry.
      spdlog::warn("{} {}: {}", req.method, req.path, e.what());
      for (const auto& [k, v] : unavailable("store-unavailable", e.what(), 2).headers)
        res.set_header(k, v);
      send_problem(res, req, 503, "store-unavailable", "Service Unavailable",
                   "the job store is unreachable just now; retry shortly");
    } catch (const InvalidSpec& e) {
      send_problem(res, req, 422, "validation", "Invalid specification",
                   std::to_string(e.errors().size()) + " field(s) are invalid",
                   {{"errors", codec::to_json(e.errors())}});
    } catch (const codec::JsonTextError& e) {
      send_problem(res, req, 400, "malformed-json", "Malformed JSON", e.what(),
                   {{"errors", json::array({{{"pointer", e.pointer()}, {"message", e.what()}}})}});
    } catch (const json::parse_error& e) {
      send_problem(res, req, 400, "malformed-json", "Malformed JSON", e.what());
    } catch (const json::exception& e) {
      send_problem(res, req, 400, "bad-request", "Bad Request", e.what());
    } catch (const std::exception& e) {
      spdlog::error("{} {}: unexpected error: {}", req.method, req.path, e.what());
      send_problem(res, req, 500, "internal", "Internal Server Error",
                   "unexpected error; see the server log");
    } catch (...) {
      spdlog::error("{} {}: unexpected non-standard exception", req.method, req.path);
      send_problem(res, req, 500, "internal", "Internal Server Error",
                   "unexpected error; see the server log");
    }
  }
};

App::App(Config config) : impl_(std::make_unique<Impl>(std::move(config))) {}

App::~App() { shutdown(std::chrono::milliseconds(0)); }

int App::bind() {
  auto& c = impl_->config;
  int port = c.port == 0 ? impl_->http.bind_to_any_port(c.host)
                         : (impl_->http.bind_to_port(c.host, c.port) ? c.port : -1);
  if (port < 0)
    throw std::runtime_error("cannot listen on " + c.host + ":" + std::to_string(c.port));
  impl_->http.widen_backlog();
  impl_->port = port;
  return port;
}

void App::listen() {
  impl_->http.listen_after_bind();
  impl_->listen_done = true;
}

void App::shutdown() {
  shutdown(std::chrono::milliseconds(static_cast<long>(impl_->config.shutdown_grace * 1000)));
}

void App::shutdown(std::chrono::milliseconds grace) {
  std::call_once(impl_->shut_once, [&] {
    // The listener stays open through the grace period, so that a new job
    // gets a 503 with Retry-After (not a refused connection), and polls and
    // health are answered; event streams end with a shutdown event.
    spdlog::info("shutting down: no new jobs; running ones have {} ms", grace.count());
    impl_->stopping = true;
    impl_->api.set_stopping();
    impl_->pool.shutdown(grace);
    spdlog::info("closing the listener");
    // stop() is a no-op until the accept loop runs; give a listen() that is
    // just starting a moment to get there.
    if (impl_->port >= 0)
      for (int i = 0; i < 2000 && !impl_->http.is_running() && !impl_->listen_done; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    impl_->http.stop();
    impl_->engine->stop();
  });
}

const Config& App::config() const { return impl_->config; }
int App::port() const { return impl_->port; }

}  // namespace otoc::server
