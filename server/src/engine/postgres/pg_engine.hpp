// The engine of many nodes on one PostgreSQL database (engine.hpp): the
// database is the queue and the record of every job and sweep; any number
// of servers share it (--database-url). Transient database errors (a
// restart of PostgreSQL, a dropped connection) are retried with backoff
// until a call's timeout, then StoreUnavailable (503 with Retry-After); the
// engine reconnects by itself when the database returns.
#pragma once

#include <memory>
#include <string>

#include "engine.hpp"

namespace otoc::server {

// Connects to `url` (postgresql://...) and migrates the database to the
// current schema (under an advisory lock). Throws StoreError, also for a
// database written by a newer otoc-server.
std::unique_ptr<Engine> open_pg_engine(const std::string& url, NodeOptions);

// The URL with its password replaced by ***, for messages and logs.
std::string redact_database_url(const std::string& url);

}  // namespace otoc::server
