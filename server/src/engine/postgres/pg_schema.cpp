#include "pg_schema.hpp"

#include <spdlog/spdlog.h>

#include "engine.hpp"

namespace otoc::server::pg {

int schema_version() { return migrations().back().version; }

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
  for (const SqlMigration& m : migrations()) {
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
