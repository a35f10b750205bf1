// PostgreSQL's group commit (group_commit.hpp) for the submissions of a
// node: each write is SQL text with its values quoted, and a batch goes to
// the server as one multi-statement query, which PostgreSQL runs as one
// transaction: one round trip and one commit for the whole burst, inserts
// of one table merged into one statement of many rows.
//
// A transient error (the connection lost, the server shutting down or
// starting up) fails the whole attempt: the writer reconnects with backoff
// and runs the batch again, with whatever was queued meanwhile, until each
// write's deadline (then StoreUnavailable). Every write can be run twice (a
// commit whose outcome is unknown is retried): an insert of an id already
// there is no error.
#pragma once

#include <chrono>
#include <functional>
#include <memory>
#include <string>

#include <pqxx/pqxx>

#include "group_commit.hpp"
#include "job.hpp"

namespace otoc::server::pg {

// One write as SQL. An insert of one row is `head (values) tail`, so that
// consecutive inserts of one head go as one statement of many rows (parsed
// and planned once); anything else is a whole statement in `row`.
struct Sql {
  Sql(std::string whole) : row(std::move(whole)) {}  // NOLINT: a statement is a write
  Sql(std::string h, std::string r, std::string t)
      : head(std::move(h)), row(std::move(r)), tail(std::move(t)) {}
  std::string head, row, tail;
  std::string statement() const { return head.empty() ? row : head + " " + row + tail; }
};

class Writer {
 public:
  using Op = std::function<Sql(pqxx::transaction_base&)>;
  // `url` as libpq reads it, `where` without the password.
  Writer(std::string url, std::string where);
  // Durable (or failed) before it returns; waits for the database up to `wait`.
  void write(Op op, std::chrono::milliseconds wait) { commit_.write(std::move(op), wait); }
  // A new job, queued, and the work channel's NOTIFY in its transaction.
  void insert(const JobRecord&, std::chrono::milliseconds wait);

 private:
  void run(GroupCommit<Op>::Batch&);
  std::exception_ptr unavailable() const;

  const std::string url_, where_;
  std::unique_ptr<pqxx::connection> conn_;  // the writer thread's
  std::string last_error_;                  // the writer thread's
  GroupCommit<Op> commit_{[this](GroupCommit<Op>::Batch& b) { run(b); }};
};

}  // namespace otoc::server::pg
