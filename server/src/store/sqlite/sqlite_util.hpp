// Thin RAII over the SQLite C API for the SQLite store and its migrations.
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "engine.hpp"

namespace otoc::server::sqlite {

inline void check(sqlite3* db, int rc, const char* what) {
  if (rc != SQLITE_OK && rc != SQLITE_DONE && rc != SQLITE_ROW)
    throw StoreError(std::string("sqlite ") + what + ": " + sqlite3_errmsg(db));
}

inline void exec(sqlite3* db, const char* sql) {
  char* msg = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &msg) != SQLITE_OK) {
    std::string text = msg ? msg : "unknown error";
    sqlite3_free(msg);
    throw StoreError(std::string("sqlite: ") + text + " in: " + sql);
  }
}

// A prepared statement with positional binds; text "" and integer 0 bind NULL
// where the column is optional, matching JobRecord's "not yet" convention.
class Stmt {
 public:
  Stmt(sqlite3* db, const char* sql) : db_(db) {
    check(db, sqlite3_prepare_v2(db, sql, -1, &st_, nullptr), "prepare");
  }
  ~Stmt() { sqlite3_finalize(st_); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;

  Stmt& text(const std::string& v, bool null_if_empty = false) {
    int rc = (null_if_empty && v.empty())
                 ? sqlite3_bind_null(st_, ++n_)
                 : sqlite3_bind_text(st_, ++n_, v.data(), int(v.size()), SQLITE_TRANSIENT);
    check(db_, rc, "bind");
    return *this;
  }
  Stmt& integer(std::int64_t v, bool null_if_zero = false) {
    int rc =
        (null_if_zero && v == 0) ? sqlite3_bind_null(st_, ++n_) : sqlite3_bind_int64(st_, ++n_, v);
    check(db_, rc, "bind");
    return *this;
  }
  Stmt& real(double v, bool null_if_zero = false) {
    int rc =
        (null_if_zero && v == 0) ? sqlite3_bind_null(st_, ++n_) : sqlite3_bind_double(st_, ++n_, v);
    check(db_, rc, "bind");
    return *this;
  }
  // Doubles as a BLOB of their bytes (this machine's order: the store is
  // not moved between architectures); null_if_empty as for text.
  Stmt& doubles(const std::vector<double>& v, bool null_if_empty = false) {
    int rc =
        (null_if_empty && v.empty())
            ? sqlite3_bind_null(st_, ++n_)
            : sqlite3_bind_blob64(st_, ++n_, v.data(), v.size() * sizeof(double), SQLITE_TRANSIENT);
    check(db_, rc, "bind");
    return *this;
  }
  bool step() {
    int rc = sqlite3_step(st_);
    check(db_, rc, "step");
    return rc == SQLITE_ROW;
  }
  std::string col_text(int i) {
    auto* p = sqlite3_column_text(st_, i);
    return p ? std::string(reinterpret_cast<const char*>(p), size_t(sqlite3_column_bytes(st_, i)))
             : std::string();
  }
  std::int64_t col_int(int i) { return sqlite3_column_int64(st_, i); }
  double col_real(int i) { return sqlite3_column_double(st_, i); }
  std::vector<double> col_doubles(int i) {
    const void* p = sqlite3_column_blob(st_, i);
    const auto bytes = static_cast<std::size_t>(sqlite3_column_bytes(st_, i));
    std::vector<double> out(bytes / sizeof(double));
    if (p && !out.empty()) std::memcpy(out.data(), p, out.size() * sizeof(double));
    return out;
  }

 private:
  sqlite3* db_;
  sqlite3_stmt* st_ = nullptr;
  int n_ = 0;
};

inline sqlite3* open(const std::filesystem::path& file) {
  sqlite3* db = nullptr;
  int rc = sqlite3_open_v2(
      file.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    std::string msg = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close(db);
    throw StoreError("cannot open " + file.string() + ": " + msg);
  }
  sqlite3_busy_timeout(db, 5000);
  return db;
}

}  // namespace otoc::server::sqlite
