#include <doctest/doctest.h>

#include <map>
#include <vector>

#include "otoc/server/config.hpp"

using otoc::server::Config;
using otoc::server::ConfigError;
using otoc::server::parse_config;

namespace {
Config parse(std::vector<const char*> args, std::map<std::string, std::string> env = {}) {
  args.insert(args.begin(), "otoc-server");
  return parse_config(int(args.size()), args.data(), [env](const char* name) -> const char* {
    auto it = env.find(name);
    return it == env.end() ? nullptr : it->second.c_str();
  });
}
}  // namespace

TEST_CASE("config: defaults, flags, OTOC_* variables, flags win") {
  auto d = parse({});
  CHECK(d.host == "127.0.0.1");
  CHECK(d.port == 8080);
  CHECK(d.data_dir == "./data");
  CHECK(d.static_dir == "./static");
  CHECK(d.queue_size == 1000);
  CHECK(d.workers >= 1);

  auto c = parse({"--port", "0", "--workers=3", "--log-format", "json", "--api-token", "t"},
                 {{"OTOC_PORT", "9000"}, {"OTOC_QUEUE_SIZE", "5"}, {"OTOC_HOST", "0.0.0.0"}});
  CHECK(c.port == 0);
  CHECK(c.workers == 3);
  CHECK(c.queue_size == 5);
  CHECK(c.host == "0.0.0.0");
  CHECK(c.log_format == "json");
  CHECK(c.api_token == "t");

  auto e = parse({}, {{"OTOC_SHUTDOWN_GRACE", "2.5"},
                      {"OTOC_RETENTION_COUNT", "7"},
                      {"OTOC_RETENTION_AGE", "60"},
                      {"OTOC_CORS_ORIGIN", "http://localhost:3000"}});
  CHECK(e.shutdown_grace == doctest::Approx(2.5));
  CHECK(e.retention_count == 7);
  CHECK(e.retention_age == doctest::Approx(60));
  CHECK(e.cors_origin == "http://localhost:3000");
}

TEST_CASE("config: bad values are refused with the option's name") {
  CHECK_THROWS_AS(parse({"--port", "70000"}), ConfigError);
  CHECK_THROWS_AS(parse({"--port", "8o"}), ConfigError);
  CHECK_THROWS_AS(parse({"--workers", "0"}), ConfigError);
  CHECK_THROWS_AS(parse({"--log-format", "xml"}), ConfigError);
  CHECK_THROWS_AS(parse({"--shutdown-grace", "-1"}), ConfigError);
  CHECK_THROWS_AS(parse({"--frobnicate", "1"}), ConfigError);
  CHECK_THROWS_AS(parse({"--port"}), ConfigError);
  CHECK_THROWS_AS(parse({}, {{"OTOC_QUEUE_SIZE", "lots"}}), ConfigError);
  CHECK_THROWS_WITH(parse({"--port", "x"}), doctest::Contains("port"));
}

TEST_CASE("config: connection, stream and request limits") {
  auto d = parse({});
  CHECK(d.max_connections == 800);
  CHECK(d.max_connections_per_client == 400);
  CHECK(d.max_streams == 400);
  CHECK(d.max_streams_per_client == 100);
  CHECK(d.request_timeout == 10);
  CHECK(d.sse_keepalive == 5);
  CHECK(d.allowed_hosts.empty());
  auto c = parse({"--max-connections", "50", "--max-streams-per-client=3", "--request-timeout",
                  "2.5", "--allowed-hosts", "Otoc.Example, other.example,,"},
                 {{"OTOC_MAX_STREAMS", "7"},
                  {"OTOC_SSE_KEEPALIVE", "0.5"},
                  {"OTOC_MAX_CONNECTIONS_PER_CLIENT", "9"}});
  CHECK(c.max_connections == 50);
  CHECK(c.max_connections_per_client == 9);
  CHECK(c.max_streams == 7);
  CHECK(c.max_streams_per_client == 3);
  CHECK(c.request_timeout == 2.5);
  CHECK(c.sse_keepalive == 0.5);
  CHECK(c.allowed_hosts == std::vector<std::string>{"otoc.example", "other.example"});
  CHECK_THROWS_AS(parse({"--max-connections", "2"}), ConfigError);
  CHECK_THROWS_AS(parse({"--request-timeout", "0"}), ConfigError);
  CHECK_THROWS_AS(parse({"--sse-keepalive", "-1"}), ConfigError);
  CHECK_THROWS_AS(parse({"--max-streams", "x"}), ConfigError);
  // The usage text keeps every long flag whole.
  const std::string usage = otoc::server::usage();
  for (const char* flag : {"--max-connections-per-client VALUE", "--max-streams-per-client VALUE",
                           "--allowed-hosts VALUE", "--request-timeout VALUE"})
    CHECK_MESSAGE(usage.find(flag) != std::string::npos, flag);
}

TEST_CASE("config: nodes on one PostgreSQL database: role, lease, attempts") {
  auto d = parse({});
  CHECK(d.role == "all");
  CHECK(d.lease_seconds == 30);
  CHECK(d.max_attempts == 3);
  CHECK(d.node_id.empty());
  const char* url = "postgresql://u@127.0.0.1/otoc";
  auto c = parse(
      {"--database-url", url, "--role", "worker", "--lease-seconds", "2.5", "--node-id", "w1"},
      {{"OTOC_MAX_ATTEMPTS", "5"}});
  CHECK(c.role == "worker");
  CHECK(c.lease_seconds == 2.5);
  CHECK(c.max_attempts == 5);
  CHECK(c.node_id == "w1");
  CHECK(parse({"--database-url", url, "--role=api"}).role == "api");
  CHECK_THROWS_WITH_AS(parse({"--role", "boss", "--database-url", url}),
                       doctest::Contains("role: expected one of all, api, worker"), ConfigError);
  // Without a shared database an api node would run no job and a worker none of its own.
  CHECK_THROWS_WITH_AS(parse({"--role", "api"}), doctest::Contains("needs --database-url"),
                       ConfigError);
  CHECK_THROWS_WITH_AS(parse({"--database-url", url, "--lease-seconds", "0.1"}),
                       doctest::Contains("lease-seconds"), ConfigError);
  CHECK_THROWS_WITH_AS(parse({"--max-attempts", "0"}), doctest::Contains("max-attempts"),
                       ConfigError);
}
