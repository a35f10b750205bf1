// The SQLite store's schema as numbered migrations (migrations/*.sql). The
// database records the version it is at (PRAGMA user_version); opening it
// applies the migrations it lacks, each in one transaction with its
// version, and refuses a database of a newer version than this build knows,
// so an older server never writes into a schema it does not understand.
#pragma once

#include <sqlite3.h>

#include <filesystem>
#include <span>

#include "sql_migration.hpp"

namespace otoc::server::sqlite {

// migrations/*.sql, in order (generated).
std::span<const SqlMigration> migrations();
int schema_version();  // the newest this build knows

int user_version(sqlite3*);
// Brings the database to schema_version(); throws StoreError naming `file`.
void migrate(sqlite3*, const std::filesystem::path& file);

}  // namespace otoc::server::sqlite
