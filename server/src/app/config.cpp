#include "otoc/server/config.hpp"

#include <cctype>
#include <charconv>
#include <cmath>
#include <map>
#include <thread>

namespace otoc::server {
namespace {

// One row per option: the flag name, its environment variable, and how to
// store a textual value into the Config.
struct Option {
  const char* flag;
  const char* env;
  const char* help;
  std::function<void(Config&, const std::string&)> set;
};

long to_long(const std::string& name, const std::string& v, long lo, long hi) {
  long out = 0;
  auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), out);
  if (ec != std::errc{} || p != v.data() + v.size() || out < lo || out > hi)
    throw ConfigError(name + ": expected an integer in [" + std::to_string(lo) + ", " +
                      std::to_string(hi) + "], got '" + v + "'");
  return out;
}

double to_seconds(const std::string& name, const std::string& v) {
  try {
    size_t used = 0;
    double d = std::stod(v, &used);
    if (used == v.size() && std::isfinite(d) && d >= 0) return d;
  } catch (const std::exception&) {
  }
  throw ConfigError(name + ": expected a non-negative number of seconds, got '" + v + "'");
}

double to_number(const std::string& name, const std::string& v) {
  try {
    size_t used = 0;
    double d = std::stod(v, &used);
    if (used == v.size() && std::isfinite(d) && d >= 0) return d;
  } catch (const std::exception&) {
  }
  throw ConfigError(name + ": expected a non-negative number, got '" + v + "'");
}

std::string one_of(const std::string& name, const std::string& v,
                   std::initializer_list<const char*> allowed) {
  std::string list;
  for (const char* a : allowed) {
    if (v == a) return v;
    list += list.empty() ? a : std::string(", ") + a;
  }
  throw ConfigError(name + ": expected one of " + list + ", got '" + v + "'");
}

const std::vector<Option>& options() {
  static const std::vector<Option> opts = {
      {"--host", "OTOC_HOST", "address to listen on (default 127.0.0.1)",
       [](Config& c, const std::string& v) { c.host = v; }},
      {"--port", "OTOC_PORT", "TCP port, 0 picks a free one (default 8080)",
       [](Config& c, const std::string& v) { c.port = int(to_long("port", v, 0, 65535)); }},
      {"--data-dir", "OTOC_DATA_DIR", "directory of the SQLite job store (default ./data)",
       [](Config& c, const std::string& v) { c.data_dir = v; }},
      {"--database-url", "OTOC_DATABASE_URL",
       "postgresql://... : the store in PostgreSQL instead of SQLite under --data-dir",
       [](Config& c, const std::string& v) {
         if (!v.starts_with("postgresql://") && !v.starts_with("postgres://"))
           throw ConfigError("database-url: expected postgresql://..., got '" + v + "'");
         c.database_url = v;
       }},
      {"--static-dir", "OTOC_STATIC_DIR", "directory served at / (default ./static)",
       [](Config& c, const std::string& v) { c.static_dir = v; }},
      {"--workers", "OTOC_WORKERS", "solver threads (default: hardware threads)",
       [](Config& c, const std::string& v) { c.workers = int(to_long("workers", v, 1, 256)); }},
      {"--queue-size", "OTOC_QUEUE_SIZE", "jobs waiting before 503 (default 1000)",
       [](Config& c, const std::string& v) {
         c.queue_size = int(to_long("queue-size", v, 1, 10'000'000));
       }},
      {"--api-token", "OTOC_API_TOKEN", "require Authorization: Bearer TOKEN (default off)",
       [](Config& c, const std::string& v) { c.api_token = v; }},
      {"--cors-origin", "OTOC_CORS_ORIGIN", "allowed CORS origin (default off)",
       [](Config& c, const std::string& v) { c.cors_origin = v; }},
      {"--log-level", "OTOC_LOG_LEVEL", "trace|debug|info|warn|error|off (default info)",
       [](Config& c, const std::string& v) {
         c.log_level = one_of("log-level", v, {"trace", "debug", "info", "warn", "error", "off"});
       }},
      {"--log-format", "OTOC_LOG_FORMAT", "text|json (default text)",
       [](Config& c, const std::string& v) {
         c.log_format = one_of("log-format", v, {"text", "json"});
       }},
      {"--shutdown-grace", "OTOC_SHUTDOWN_GRACE",
       "seconds running jobs may finish on SIGTERM (default 30)",
       [](Config& c, const std::string& v) { c.shutdown_grace = to_seconds("shutdown-grace", v); }},
      {"--retention-count", "OTOC_RETENTION_COUNT", "finished jobs kept, 0 = all (default 1000)",
       [](Config& c, const std::string& v) {
         c.retention_count = to_long("retention-count", v, 0, 1'000'000'000);
       }},
      {"--retention-age", "OTOC_RETENTION_AGE",
       "seconds finished jobs are kept, 0 = forever (default 0)",
       [](Config& c, const std::string& v) { c.retention_age = to_seconds("retention-age", v); }},
      {"--http-threads", "OTOC_HTTP_THREADS",
       "connection threads kept ready; more start on demand (default 64)",
       [](Config& c, const std::string& v) {
         c.http_threads = int(to_long("http-threads", v, 2, 4096));
       }},
      {"--job-timeout", "OTOC_JOB_TIMEOUT",
       "seconds a job may run, then it fails keeping its best control; 0 = no limit (default 900)",
       [](Config& c, const std::string& v) { c.job_timeout = to_seconds("job-timeout", v); }},
      {"--max-work", "OTOC_MAX_WORK",
       "largest grid intervals x (iterations + 1) of a job, 0 = no cap (default 1e10)",
       [](Config& c, const std::string& v) { c.max_work = to_number("max-work", v); }},
      {"--max-request-memory", "OTOC_MAX_REQUEST_MEMORY",
       "bytes a job's (or a sweep point's) solve may take by its estimate, 0 = no cap "
       "(default 9e8)",
       [](Config& c, const std::string& v) {
         c.max_request_memory = to_number("max-request-memory", v);
       }},
      {"--max-keep-bytes", "OTOC_MAX_KEEP_BYTES",
       "bytes of whole results one keep=full sweep may store, 0 = no cap (default 1e9)",
       [](Config& c, const std::string& v) { c.max_keep_bytes = to_number("max-keep-bytes", v); }},
      {"--max-queued-points", "OTOC_MAX_QUEUED_POINTS",
       "sweep points waiting to run, over all sweeps; beyond, 503 (default 200000)",
       [](Config& c, const std::string& v) {
         c.max_queued_points = to_long("max-queued-points", v, 0, 1'000'000'000);
       }},
      {"--max-heavy-reads", "OTOC_MAX_HEAVY_READS",
       "reads that recompute a result or build a table at once; beyond, 503 (default 4)",
       [](Config& c, const std::string& v) {
         c.max_heavy_reads = int(to_long("max-heavy-reads", v, 1, 10'000));
       }},
      {"--express-work", "OTOC_EXPRESS_WORK",
       "jobs up to this work also run on a reserved worker, 0 = none (default 2e7)",
       [](Config& c, const std::string& v) { c.express_work = to_number("express-work", v); }},
      {"--role", "OTOC_ROLE",
       "all|api|worker: api nodes run no workers; needs --database-url unless all (default all)",
       [](Config& c, const std::string& v) {
         c.role = one_of("role", v, {"all", "api", "worker"});
       }},
      {"--lease-seconds", "OTOC_LEASE_SECONDS",
       "PostgreSQL: seconds a node holds a job without a heartbeat before another node re-runs it "
       "(default 30)",
       [](Config& c, const std::string& v) {
         c.lease_seconds = to_seconds("lease-seconds", v);
         if (c.lease_seconds < 0.5) throw ConfigError("lease-seconds: at least 0.5 s");
       }},
      {"--max-attempts", "OTOC_MAX_ATTEMPTS",
       "runs of a job (or a sweep chunk) that a crash, a restart or a lost node stopped before "
       "it fails as lost (default 3)",
       [](Config& c, const std::string& v) {
         c.max_attempts = int(to_long("max-attempts", v, 1, 1000));
       }},
      {"--node-id", "OTOC_NODE_ID", "PostgreSQL: this node's name (default: host name and pid)",
       [](Config& c, const std::string& v) { c.node_id = v; }},
      {"--max-connections", "OTOC_MAX_CONNECTIONS", "open connections at most (default 800)",
       [](Config& c, const std::string& v) {
         c.max_connections = int(to_long("max-connections", v, 4, 100'000));
       }},
      {"--max-connections-per-client", "OTOC_MAX_CONNECTIONS_PER_CLIENT",
       "open connections from one address at most (default 400)",
       [](Config& c, const std::string& v) {
         c.max_connections_per_client = int(to_long("max-connections-per-client", v, 1, 100'000));
       }},
      {"--max-streams", "OTOC_MAX_STREAMS", "open event streams at most (default 400)",
       [](Config& c, const std::string& v) {
         c.max_streams = int(to_long("max-streams", v, 0, 100'000));
       }},
      {"--max-streams-per-client", "OTOC_MAX_STREAMS_PER_CLIENT",
       "open event streams from one address at most (default 100)",
       [](Config& c, const std::string& v) {
         c.max_streams_per_client = int(to_long("max-streams-per-client", v, 0, 100'000));
       }},
      {"--request-timeout", "OTOC_REQUEST_TIMEOUT",
       "seconds a client has to send a request's headers and body (default 10)",
       [](Config& c, const std::string& v) {
         c.request_timeout = to_seconds("request-timeout", v);
         if (c.request_timeout < 0.1) throw ConfigError("request-timeout: at least 0.1 s");
       }},
      {"--sse-keepalive", "OTOC_SSE_KEEPALIVE",
       "seconds between keep-alive comments on a quiet event stream (default 5)",
       [](Config& c, const std::string& v) {
         c.sse_keepalive = to_seconds("sse-keepalive", v);
         if (c.sse_keepalive < 0.05) throw ConfigError("sse-keepalive: at least 0.05 s");
       }},
      {"--allowed-hosts", "OTOC_ALLOWED_HOSTS",
       "Host names accepted without a token, comma-separated; * = any (default: IP "
       "literals, localhost, --host)",
       [](Config& c, const std::string& v) {
         c.allowed_hosts.clear();
         std::string item;
         for (char ch : v + ",") {
           if (ch != ',') {
             if (ch != ' ') item += static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
           } else if (!item.empty()) {
             c.allowed_hosts.push_back(item);
             item.clear();
           }
         }
       }},
  };
  return opts;
}

}  // namespace

std::string usage() {
  std::string out = "usage: otoc-server [options]\n\n";
  for (const auto& o : options()) {
    std::string left = std::string("  ") + o.flag + " VALUE";
    left.resize(std::max<std::size_t>(left.size() + 1, 26), ' ');
    out += left + o.help + "  [" + o.env + "]\n";
  }
  return out;
}

Config parse_config(int argc, const char* const* argv, const EnvLookup& env) {
  Config c;
  // Environment first, so that flags given on the command line override it.
  for (const auto& o : options())
    if (const char* v = env ? env(o.env) : nullptr; v && *v) o.set(c, v);

  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") throw HelpRequested(usage());
    std::string value;
    bool has_value = false;
    if (auto eq = arg.find('='); eq != std::string::npos) {
      value = arg.substr(eq + 1);
      arg.resize(eq);
      has_value = true;
    }
    const Option* match = nullptr;
    for (const auto& o : options())
      if (arg == o.flag) match = &o;
    if (!match) throw ConfigError("unknown option '" + arg + "' (see --help)");
    if (!has_value) {
      if (i + 1 >= argc) throw ConfigError(arg + " needs a value");
      value = argv[++i];
    }
    match->set(c, value);
  }
  if (c.role != "all" && c.database_url.empty())
    throw ConfigError("role: --role " + c.role +
                      " needs --database-url (nodes share a PostgreSQL database)");
  if (c.workers == 0) c.workers = int(std::max(1u, std::thread::hardware_concurrency()));
  return c;
}

}  // namespace otoc::server
