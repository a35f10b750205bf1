// The PostgreSQL engine's schema as numbered migrations (migrations/*.sql),
// recorded in a schema_migrations table (one row per applied version).
// Opening a database applies the migrations it lacks under an advisory lock,
// so that servers starting together on one database migrate it once, each
// migration in one transaction with its row; a database of a newer version
// than this build knows is refused, so an older server never writes into a
// schema it does not understand. Independent of the SQLite store's numbering.
#pragma once

#include <span>
#include <string>

#include <pqxx/pqxx>

#include "sql_migration.hpp"

namespace otoc::server::pg {

// migrations/*.sql, in order (generated).
std::span<const SqlMigration> migrations();
int schema_version();  // the newest this build knows

// The newest version recorded in the database, 0 for none.
int applied_version(pqxx::connection_base&);
// Brings the database to schema_version(); throws StoreError naming `where`
// (the URL without its password).
void migrate(pqxx::connection_base&, const std::string& where);

// The key of the advisory lock migrations run under.
constexpr long long kMigrationLock = 0x6f746f63'0001;  // "otoc", 1

}  // namespace otoc::server::pg
