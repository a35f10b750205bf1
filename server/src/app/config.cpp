#include "otoc/server/config.hpp"

#include <cctype>
#include <charconv>
#include <cmath>
#include <map>
#include <thread>

namespace otoc::server {
namespace {

// How an option stores a textual value into the Config; `name` is its flag
// without the dashes, as its errors name it.
using Setter = std::function<void(Config&, const std::string& name, const std::string& v)>;

// One row per option: the flag name, its environment variable, and how to
// store a textual value into the Config.
struct Option {
  const char* flag;
  const char* env;
  const char* help;
  Setter set;
};

long to_long(const std::string& name, const std::string& v, long lo, long hi) {
  long out = 0;
  auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), out);
  if (ec != std::errc{} || p != v.data() + v.size() || out < lo || out > hi)
    throw ConfigError(name + ": expected an integer in [" + std::to_string(lo) + ", " +
                      std::to_string(hi) + "], got '" + v + "'");
  return out;
}

double to_double(const std::string& name, const std::string& v, const char* what) {
  try {
    size_t used = 0;
    double d = std::stod(v, &used);
    if (used == v.size() && std::isfinite(d) && d >= 0) return d;
  } catch (const std::exception&) {
  }
  throw ConfigError(name + ": expected a non-negative " + what + ", got '" + v + "'");
}

template <typename T>
Setter integer(T Config::*member, long lo, long hi) {
  return [=](Config& c, const std::string& name, const std::string& v) {
    c.*member = static_cast<T>(to_long(name, v, lo, hi));
  };
}

Setter number(double Config::*member) {
  return [=](Config& c, const std::string& name, const std::string& v) {
    c.*member = to_double(name, v, "number");
  };
}

// Seconds, at least `least` (its text `shown`) when given.
Setter seconds(double Config::*member, double least = 0, const char* shown = "") {
  return [=](Config& c, const std::string& name, const std::string& v) {
    c.*member = to_double(name, v, "number of seconds");
    if (c.*member < least) throw ConfigError(name + ": at least " + shown + " s");
  };
}

Setter text(std::string Config::*member) {
  return [=](Config& c, const std::string&, const std::string& v) { c.*member = v; };
}

Setter one_of(std::string Config::*member, std::vector<const char*> allowed) {
  return [=](Config& c, const std::string& name, const std::string& v) {
    std::string list;
    for (const char* a : allowed) {
      if (v == a) {
        c.*member = v;
        return;
      }
      list += list.empty() ? a : std::string(", ") + a;
    }
    throw ConfigError(name + ": expected one of " + list + ", got '" + v + "'");
  };
}

const std::vector<Option>& options() {
  static const std::vector<Option> opts = {
      {"--host", "OTOC_HOST", "address to listen on (default 127.0.0.1)", text(&Config::host)},
      {"--port", "OTOC_PORT", "TCP port, 0 picks a free one (default 8080)",
       integer(&Config::port, 0, 65535)},
      {"--data-dir", "OTOC_DATA_DIR", "directory of the SQLite job store (default ./data)",
       text(&Config::data_dir)},
      {"--database-url", "OTOC_DATABASE_URL",
       "postgresql://... : the store in PostgreSQL instead of SQLite under --data-dir",
       [](Config& c, const std::string&, const std::string& v) {
         if (!v.starts_with("postgresql://") && !v.starts_with("postgres://"))
           throw ConfigError("database-url: expected postgresql://..., got '" + v + "'");
         c.database_url = v;
       }},
      {"--static-dir", "OTOC_STATIC_DIR", "directory served at / (default ./static)",
       text(&Config::static_dir)},
      {"--workers", "OTOC_WORKERS", "solver threads (default: hardware threads)",
       integer(&Config::workers, 1, 256)},
      {"--queue-size", "OTOC_QUEUE_SIZE", "jobs waiting before 503 (default 1000)",
       integer(&Config::queue_size, 1, 10'000'000)},
      {"--api-token", "OTOC_API_TOKEN", "require Authorization: Bearer TOKEN (default off)",
       text(&Config::api_token)},
      {"--cors-origin", "OTOC_CORS_ORIGIN", "allowed CORS origin (default off)",
       text(&Config::cors_origin)},
      {"--log-level", "OTOC_LOG_LEVEL", "trace|debug|info|warn|error|off (default info)",
       one_of(&Config::log_level, {"trace", "debug", "info", "warn", "error", "off"})},
      {"--log-format", "OTOC_LOG_FORMAT", "text|json (default text)",
       one_of(&Config::log_format, {"text", "json"})},
      {"--shutdown-grace", "OTOC_SHUTDOWN_GRACE",
       "seconds running jobs may finish on SIGTERM (default 30)", seconds(&Config::shutdown_grace)},
      {"--retention-count", "OTOC_RETENTION_COUNT", "finished jobs kept, 0 = all (default 1000)",
       integer(&Config::retention_count, 0, 1'000'000'000)},
      {"--retention-age", "OTOC_RETENTION_AGE",
       "seconds finished jobs are kept, 0 = forever (default 0)", seconds(&Config::retention_age)},
      {"--http-threads", "OTOC_HTTP_THREADS",
       "connection threads kept ready; more start on demand (default 64)",
       integer(&Config::http_threads, 2, 4096)},
      {"--job-timeout", "OTOC_JOB_TIMEOUT",
       "seconds a job may run, then it fails keeping its best control; 0 = no limit (default 900)",
       seconds(&Config::job_timeout)},
      {"--max-work", "OTOC_MAX_WORK",
       "largest grid intervals x (iterations + 1) of a job, 0 = no cap (default 1e10)",
       number(&Config::max_work)},
      {"--max-request-memory", "OTOC_MAX_REQUEST_MEMORY",
       "bytes a job's (or a sweep point's) solve may take by its estimate, 0 = no cap "
       "(default 9e8)",
       number(&Config::max_request_memory)},
      {"--max-keep-bytes", "OTOC_MAX_KEEP_BYTES",
       "bytes of whole results one keep=full sweep may store, 0 = no cap (default 1e9)",
       number(&Config::max_keep_bytes)},
      {"--max-queued-points", "OTOC_MAX_QUEUED_POINTS",
       "sweep points waiting to run, over all sweeps; beyond, 503 (default 200000)",
       integer(&Config::max_queued_points, 0, 1'000'000'000)},
      {"--max-heavy-reads", "OTOC_MAX_HEAVY_READS",
       "reads that recompute a result or build a table at once; beyond, 503 (default 4)",
       integer(&Config::max_heavy_reads, 1, 10'000)},
      {"--express-work", "OTOC_EXPRESS_WORK",
       "jobs up to this work also run on a reserved worker, 0 = none (default 2e7)",
       number(&Config::express_work)},
      {"--role", "OTOC_ROLE",
       "all|api|worker: api nodes run no workers; needs --database-url unless all (default all)",
       one_of(&Config::role, {"all", "api", "worker"})},
      {"--lease-seconds", "OTOC_LEASE_SECONDS",
       "PostgreSQL: seconds a node holds a job without a heartbeat before another node re-runs it "
       "(default 30)",
       seconds(&Config::lease_seconds, 0.5, "0.5")},
      {"--max-attempts", "OTOC_MAX_ATTEMPTS",
       "runs of a job (or a sweep chunk) that a crash, a restart or a lost node stopped before "
       "it fails as lost (default 3)",
       integer(&Config::max_attempts, 1, 1000)},
      {"--node-id", "OTOC_NODE_ID", "PostgreSQL: this node's name (default: host name and pid)",
       text(&Config::node_id)},
      {"--max-connections", "OTOC_MAX_CONNECTIONS", "open connections at most (default 800)",
       integer(&Config::max_connections, 4, 100'000)},
      {"--max-connections-per-client", "OTOC_MAX_CONNECTIONS_PER_CLIENT",
       "open connections from one address at most (default 400)",
       integer(&Config::max_connections_per_client, 1, 100'000)},
      {"--max-streams", "OTOC_MAX_STREAMS", "open event streams at most (default 400)",
       integer(&Config::max_streams, 0, 100'000)},
      {"--max-streams-per-client", "OTOC_MAX_STREAMS_PER_CLIENT",
       "open event streams from one address at most (default 100)",
       integer(&Config::max_streams_per_client, 0, 100'000)},
      {"--request-timeout", "OTOC_REQUEST_TIMEOUT",
       "seconds a client has to send a request's headers and body (default 10)",
       seconds(&Config::request_timeout, 0.1, "0.1")},
      {"--sse-keepalive", "OTOC_SSE_KEEPALIVE",
       "seconds between keep-alive comments on a quiet event stream (default 5)",
       seconds(&Config::sse_keepalive, 0.05, "0.05")},
      {"--allowed-hosts", "OTOC_ALLOWED_HOSTS",
       "Host names accepted without a token, comma-separated; * = any (default: IP "
       "literals, localhost, --host)",
       [](Config& c, const std::string&, const std::string& v) {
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
    if (const char* v = env ? env(o.env) : nullptr; v && *v) o.set(c, o.flag + 2, v);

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
    match->set(c, match->flag + 2, value);
  }
  if (c.role != "all" && c.database_url.empty())
    throw ConfigError("role: --role " + c.role +
                      " needs --database-url (nodes share a PostgreSQL database)");
  if (c.workers == 0) c.workers = int(std::max(1u, std::thread::hardware_concurrency()));
  return c;
}

}  // namespace otoc::server
