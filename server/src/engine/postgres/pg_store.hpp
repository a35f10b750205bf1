// The PostgreSQL implementation of the job store (--database-url). The same
// contract as the SQLite store: each write durable (committed) before it
// returns, one schema of numbered migrations. Transient database errors (a
// restart of PostgreSQL, a dropped connection) are retried with backoff: a
// write waits for the database up to its class's timeout and then throws
// StoreUnavailable, which the API answers with 503 and Retry-After; the
// store reconnects by itself when the database returns.
#pragma once

#include <chrono>
#include <memory>
#include <string>

#include "cluster.hpp"
#include "store.hpp"

namespace otoc::server {

struct PgStoreOptions {
  // How long a write waits for an unreachable database before it gives up:
  // writes on a client's request (submit, delete) answer 503 soon; the
  // workers' writes (start, end of a job, a sweep's point) wait longer, so
  // that a restart of PostgreSQL costs no finished work.
  std::chrono::milliseconds request_timeout{2000};
  std::chrono::milliseconds worker_timeout{std::chrono::minutes(5)};
  // Reads retry this long before StoreUnavailable.
  std::chrono::milliseconds read_timeout{1000};
};

// Connects to `url` (postgresql://...) and migrates the database to the
// current schema (under an advisory lock). Any number of servers share one
// database (cluster.hpp). Throws StoreError, also for a database written by
// a newer otoc-server.
std::unique_ptr<Store> open_pg_store(const std::string& url, PgStoreOptions = {});

// Connects to `url`; the schema is migrated already (open_pg_store).
std::unique_ptr<Cluster> open_pg_cluster(const std::string& url, ClusterOptions);

// The URL with its password replaced by ***, for messages and logs.
std::string redact_database_url(const std::string& url);

}  // namespace otoc::server
