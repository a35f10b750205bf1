// Server configuration: command-line flags, each with an OTOC_* environment
// variable as fallback (flag > environment > default).
#pragma once

#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace otoc::server {

struct Config {
  std::string host = "127.0.0.1";
  int port = 8080;  // 0 picks a free port
  std::string data_dir = "./data";
  std::string database_url;  // postgresql://...: the store is there; empty = SQLite in data_dir
  std::string static_dir = "./static";
  int workers = 0;                  // 0 = hardware threads
  int queue_size = 1000;            // queued (not yet running) jobs
  std::string api_token;            // empty = no authentication
  std::string cors_origin;          // empty = CORS off
  std::string log_level = "info";   // trace, debug, info, warn, error, off
  std::string log_format = "text";  // text or json (one JSON object per line)
  double shutdown_grace = 30;       // seconds running jobs may finish on SIGTERM
  long retention_count = 1000;      // finished jobs kept (0 = no limit)
  double retention_age = 0;         // seconds a finished job is kept (0 = no limit)
  int http_threads = 64;            // connection threads kept ready (more start on demand)
  // Connections: at most max_connections open at once, max_connections_per_client
  // from one client address; beyond either a connection gets 503 and is closed.
  int max_connections = 800;
  int max_connections_per_client = 400;
  // Event streams (jobs and sweeps): at most max_streams open, and
  // max_streams_per_client from one address; beyond either, 503 + Retry-After.
  int max_streams = 400;
  int max_streams_per_client = 100;
  double request_timeout = 10;  // seconds to send one request's headers and body, in all
  double sse_keepalive = 5;     // seconds without an event before a ": keep-alive" comment
  // Host names accepted in the Host header when no token is set (DNS rebinding);
  // IP literals, localhost and the listen host always are; "*" turns the check off.
  std::vector<std::string> allowed_hosts;
  double job_timeout = 900;  // seconds a job may run before it fails (0 = no limit)
  double max_work = 1e10;    // estimated work a job may have (0 = no cap)
  // The resource model's budgets (0 = no cap): one solve's estimated peak
  // bytes (a job, or a sweep's point), the bytes a keep = full sweep may
  // store, and the sweep points waiting to run, over all sweeps.
  double max_request_memory = 900e6;
  double max_keep_bytes = 1e9;
  long max_queued_points = 200'000;
  // Reads that recompute or build much (heavy_reads.hpp) at once at most;
  // together within max_request_memory.
  int max_heavy_reads = 4;
  double express_work = 2e7;  // jobs up to this work also run on the express worker
  // Nodes sharing one PostgreSQL database (--database-url).
  std::string role = "all";   // all: API and workers; api: no workers; worker: workers, and the API
  double lease_seconds = 30;  // a claimed job's lease, renewed by heartbeat
  int max_attempts = 3;       // runs of a job whose node died before it fails as `lost`
  std::string node_id;        // empty = host name and process id
};

class ConfigError : public std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Thrown by parse_config for --help; what() is the usage text.
class HelpRequested : public std::runtime_error {
  using std::runtime_error::runtime_error;
};

using EnvLookup = std::function<const char*(const char*)>;

// Throws ConfigError naming the bad flag or variable.
Config parse_config(int argc, const char* const* argv, const EnvLookup& env);

std::string usage();

}  // namespace otoc::server
