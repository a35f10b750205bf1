// A migration as a numbered .sql file of its engine's migrations/ folder,
// compiled into the binary (server/embed_sql.cmake). Never edited once
// released: a change is a new file.
#pragma once

#include <span>

namespace otoc::server {

struct SqlMigration {
  int version;        // 1, 2, ...: the database's version once applied
  const char* about;  // the file's first line, for the log
  const char* sql;
};

}  // namespace otoc::server
