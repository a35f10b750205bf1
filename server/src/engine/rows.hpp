// The stored columns of a job and of a sweep, in the order both stores
// select them, and the one reading of a row back into its record, for
// SQLite and PostgreSQL alike. A Row has text(i) ("" for NULL), integer(i)
// and real(i) (0 for NULL).
#pragma once

#include <stdexcept>
#include <string>

#include "engine.hpp"
#include "job.hpp"

namespace otoc::server {

inline constexpr const char* kJobColumns =
    "id, status, problem, request, spec, idempotency_key, created_ms, started_ms, finished_ms,"
    " summary, error, attempts, restarts, work, annotation";
inline constexpr int kJobColumnCount = 15;
inline constexpr const char* kSweepColumns =
    "id, status, request, document, idempotency_key, created_ms, started_ms, finished_ms, points";
inline constexpr int kSweepColumnCount = 9;

// A column this version cannot read means the database was not written by
// an otoc-server of its schema: say which record and column rather than guess.
template <typename Parse>
auto read_column(const std::string& id, const char* column, const std::string& text, Parse parse) {
  try {
    return parse(text);
  } catch (const std::exception& e) {
    throw StoreError("record " + id + ": the stored " + column + " is not readable (" + e.what() +
                     "); the database is damaged or was written by another program");
  }
}

inline JobStatus status_column(const std::string& id, const std::string& text) {
  return read_column(id, "status", text, [](const std::string& t) {
    if (auto v = parse_job_status(t)) return *v;
    throw std::invalid_argument("'" + t + "' is not one of " + job_status_names());
  });
}

// The kJobColumns of `row` from column `f` on.
template <typename Row>
JobRecord job_from_row(const Row& row, int f = 0) {
  JobRecord r;
  r.id = row.text(f);
  r.status = status_column(r.id, row.text(f + 1));
  r.problem = read_column(r.id, "problem", row.text(f + 2), [](const std::string& s) {
    if (auto v = parse_problem_kind(s)) return *v;
    throw std::invalid_argument("'" + s + "' is not a problem");
  });
  r.request = row.text(f + 3);
  r.spec = row.text(f + 4);
  r.idempotency_key = row.text(f + 5);
  r.created_ms = row.integer(f + 6);
  r.started_ms = row.integer(f + 7);
  r.finished_ms = row.integer(f + 8);
  if (auto text = row.text(f + 9); !text.empty())
    r.summary = read_column(r.id, "summary", text, [](const std::string& s) {
      return summary_from_json(nlohmann::json::parse(s));
    });
  if (auto text = row.text(f + 10); !text.empty())
    r.error = read_column(r.id, "error", text, [](const std::string& s) {
      return error_from_json(nlohmann::json::parse(s));
    });
  r.attempts = static_cast<int>(row.integer(f + 11));
  r.restarts = static_cast<int>(row.integer(f + 12));
  r.work = row.real(f + 13);
  if (auto text = row.text(f + 14); !text.empty())
    r.annotation = read_column(r.id, "annotation", text, [](const std::string& s) {
      return annotation_from_json(nlohmann::json::parse(s));
    });
  return r;
}

template <typename Row>
SweepRecord sweep_from_row(const Row& row, int f = 0) {
  SweepRecord r;
  r.id = row.text(f);
  r.status = status_column(r.id, row.text(f + 1));
  r.request = row.text(f + 2);
  r.document = row.text(f + 3);
  r.idempotency_key = row.text(f + 4);
  r.created_ms = row.integer(f + 5);
  r.started_ms = row.integer(f + 6);
  r.finished_ms = row.integer(f + 7);
  r.points = static_cast<std::size_t>(row.integer(f + 8));
  return r;
}

}  // namespace otoc::server
