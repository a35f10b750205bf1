#include "pg_schema.hpp"

#include <array>

#include <spdlog/spdlog.h>

#include "store.hpp"

namespace otoc::server::pg {

namespace {

constexpr std::array kMigrations = {
    // The SQLite store's schema at its version 3: jobs, sweeps and the
    // finished points of a sweep. Times are milliseconds since the epoch,
    // NULL for "not yet"; documents are JSON text, kept byte for byte.
    Migration{1, "jobs, sweeps and their finished points",
              "CREATE TABLE jobs ("
              " id TEXT PRIMARY KEY,"
              " status TEXT NOT NULL,"
              " problem TEXT NOT NULL,"
              " request TEXT NOT NULL,"
              " spec TEXT NOT NULL,"
              " idempotency_key TEXT UNIQUE,"
              " created_ms BIGINT NOT NULL,"
              " started_ms BIGINT,"
              " finished_ms BIGINT,"
              " summary TEXT,"
              " error TEXT,"
              " attempts INTEGER NOT NULL DEFAULT 0,"
              " restarts INTEGER NOT NULL DEFAULT 0,"
              " result TEXT);"
              "CREATE TABLE sweeps ("
              " id TEXT PRIMARY KEY,"
              " status TEXT NOT NULL,"
              " request TEXT NOT NULL,"
              " document TEXT NOT NULL,"
              " idempotency_key TEXT UNIQUE,"
              " created_ms BIGINT NOT NULL,"
              " started_ms BIGINT,"
              " finished_ms BIGINT,"
              " points BIGINT NOT NULL);"
              "CREATE TABLE sweep_points ("
              " sweep_id TEXT NOT NULL,"
              " idx BIGINT NOT NULL,"
              " status TEXT NOT NULL,"
              " row TEXT NOT NULL,"
              " result TEXT,"
              " PRIMARY KEY (sweep_id, idx));"},
    // The queue's columns for nodes that share the database (pg_queue.hpp):
    // who runs a job, until when, and the token that fences its writes.
    Migration{2, "job leases: owner, expiry and fencing token",
              "ALTER TABLE jobs ADD COLUMN lease_owner TEXT,"
              " ADD COLUMN lease_until TIMESTAMPTZ,"
              " ADD COLUMN lease_token BIGINT;"
              "CREATE SEQUENCE job_lease_tokens;"
              "CREATE INDEX jobs_queued ON jobs (id) WHERE status = 'queued';"
              "CREATE INDEX jobs_leased ON jobs (lease_until) WHERE status = 'running';"},
    // Compact results, as in the SQLite store's version 4: the final control
    // (doubles, native byte order) and the document's small members; a
    // result stored whole before stays in `result`, byte for byte.
    Migration{3, "compact job results: the final control and the small members",
              "ALTER TABLE jobs ADD COLUMN solution TEXT, ADD COLUMN control BYTEA;"},
    // Many nodes on one database (issue 11): the live nodes, a cancel asked
    // on one node for a job another runs, and one row per run of a job (who
    // ran it under which lease, from when to when) for the audit that no
    // job ever ran twice at once.
    Migration{4, "nodes, cross-node cancel requests and the run log",
              "CREATE TABLE nodes ("
              " id TEXT PRIMARY KEY,"
              " role TEXT NOT NULL,"
              " workers INTEGER NOT NULL,"
              " lease_seconds DOUBLE PRECISION NOT NULL,"
              " started_at TIMESTAMPTZ NOT NULL DEFAULT clock_timestamp(),"
              " heartbeat_at TIMESTAMPTZ NOT NULL DEFAULT clock_timestamp());"
              "ALTER TABLE jobs ADD COLUMN cancel_requested BOOLEAN NOT NULL DEFAULT false;"
              "CREATE TABLE job_runs ("
              " job_id TEXT NOT NULL,"
              " node TEXT NOT NULL,"
              " lease_token BIGINT PRIMARY KEY,"
              " attempt INTEGER NOT NULL,"
              " started_at TIMESTAMPTZ NOT NULL DEFAULT clock_timestamp(),"
              " ended_at TIMESTAMPTZ,"
              " outcome TEXT);"
              "CREATE INDEX job_runs_job ON job_runs (job_id);"},
    // A sweep's points spread across nodes (pg_sweeps.hpp): index ranges
    // claimed and leased as jobs are, the points each holds stored so far
    // (the sweep's counts without a scan of its points), and the node that
    // solved each point. Sweeps of an earlier version get their chunks here,
    // counted from the points they have (an unfinished one's are queued).
    Migration{5, "sweep chunks: points claimed in leased index ranges",
              "CREATE TABLE sweep_chunks ("
              " sweep_id TEXT NOT NULL REFERENCES sweeps (id) ON DELETE CASCADE,"
              " lo BIGINT NOT NULL,"
              " hi BIGINT NOT NULL,"
              " state TEXT NOT NULL DEFAULT 'queued',"
              " lease_owner TEXT,"
              " lease_until TIMESTAMPTZ,"
              " lease_token BIGINT,"
              " attempts INTEGER NOT NULL DEFAULT 0,"
              " succeeded BIGINT NOT NULL DEFAULT 0,"
              " failed BIGINT NOT NULL DEFAULT 0,"
              " PRIMARY KEY (sweep_id, lo));"
              "CREATE INDEX sweep_chunks_queued ON sweep_chunks (sweep_id, lo)"
              " WHERE state = 'queued';"
              "CREATE INDEX sweep_chunks_leased ON sweep_chunks (lease_until)"
              " WHERE state = 'running';"
              "ALTER TABLE sweep_points ADD COLUMN node TEXT;"
              "INSERT INTO sweep_chunks (sweep_id, lo, hi, state)"
              " SELECT s.id, g, least(g + 64, s.points),"
              " CASE WHEN s.finished_ms IS NULL THEN 'queued' ELSE 'done' END"
              " FROM sweeps s, generate_series(0, s.points - 1, 64) g;"
              "UPDATE sweep_chunks c SET"
              " succeeded = (SELECT count(*) FROM sweep_points p WHERE p.sweep_id = c.sweep_id"
              "   AND p.idx >= c.lo AND p.idx < c.hi AND p.status = 'succeeded'),"
              " failed = (SELECT count(*) FROM sweep_points p WHERE p.sweep_id = c.sweep_id"
              "   AND p.idx >= c.lo AND p.idx < c.hi AND p.status <> 'succeeded');"},
    // The express lane on PostgreSQL: a job's estimated work (grid intervals
    // x (iterations + 1)), written with the submission, so that an express
    // worker claims only short jobs. NULL for jobs queued before: never express.
    Migration{6, "the estimated work of a job, for the express lane's claim",
              "ALTER TABLE jobs ADD COLUMN work DOUBLE PRECISION;"},
};

}  // namespace

std::span<const Migration> migrations() { return kMigrations; }

int schema_version() { return kMigrations.back().version; }

int applied_version(pqxx::connection_base& c) {
  pqxx::nontransaction tx(c);
  auto exists = tx.exec1("SELECT to_regclass('schema_migrations') IS NOT NULL");
  if (!exists[0].as<bool>()) return 0;
  return tx.exec1("SELECT coalesce(max(version), 0) FROM schema_migrations")[0].as<int>();
}

void migrate(pqxx::connection_base& c, const std::string& where) {
  // A session lock: held across the transactions below, released on every
  // way out (and by the server if this process dies).
  {
    pqxx::nontransaction lock(c);
    lock.exec_params("SELECT pg_advisory_lock($1)", kMigrationLock);
  }
  struct Unlock {
    pqxx::connection_base& c;
    ~Unlock() {
      try {
        pqxx::nontransaction tx(c);
        tx.exec_params("SELECT pg_advisory_unlock($1)", kMigrationLock);
      } catch (const std::exception&) {  // a broken connection has dropped it already
      }
    }
  } unlock{c};

  const int found = applied_version(c);
  if (found > schema_version())
    throw StoreError("the PostgreSQL database " + where + " has schema version " +
                     std::to_string(found) + ", newer than this otoc-server knows (" +
                     std::to_string(schema_version()) +
                     "): it was written by a newer otoc-server. Run that version on it, or use "
                     "another --database-url.");
  const bool fresh = found == 0;
  for (const Migration& m : kMigrations) {
    if (m.version <= found) continue;
    try {
      pqxx::work tx(c);
      tx.exec(
          "CREATE TABLE IF NOT EXISTS schema_migrations ("
          " version INTEGER PRIMARY KEY,"
          " about TEXT NOT NULL,"
          " applied_at TIMESTAMPTZ NOT NULL DEFAULT now())");
      tx.exec(m.sql);
      tx.exec_params("INSERT INTO schema_migrations (version, about) VALUES ($1, $2)", m.version,
                     std::string(m.about));
      tx.commit();
    } catch (const std::exception& e) {
      throw StoreError("cannot migrate the PostgreSQL database " + where + " to schema version " +
                       std::to_string(m.version) + " (" + m.about + "): " + e.what());
    }
    if (!fresh)
      spdlog::info("store: {} migrated to schema version {} ({})", where, m.version, m.about);
  }
}

}  // namespace otoc::server::pg
