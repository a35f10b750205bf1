#include "pg_writer.hpp"

#include <cmath>
#include <cstdio>
#include <thread>

#include <spdlog/spdlog.h>

#include "pg_pool.hpp"
#include "pg_queue.hpp"

namespace otoc::server::pg {

namespace {

using Clock = std::chrono::steady_clock;

// The batch as one text: runs of inserts with one head merged.
std::string batch_sql(const std::vector<Sql>& parts) {
  std::string out;
  for (std::size_t i = 0; i < parts.size();) {
    if (parts[i].head.empty()) {
      out += parts[i++].row + ";\n";
      continue;
    }
    out += parts[i].head + " " + parts[i].row;
    std::size_t j = i + 1;
    for (; j < parts.size() && parts[j].head == parts[i].head && parts[j].tail == parts[i].tail;
         ++j)
      out += ", " + parts[j].row;
    out += parts[i].tail + ";\n";
    i = j;
  }
  return out;
}

// A work estimate, exactly (as %.17g; always finite and positive when known).
std::string work_or_null(double v) {
  if (!(v > 0) || !std::isfinite(v)) return "NULL";
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", v);
  return text;
}

}  // namespace

Writer::Writer(std::string url, std::string where)
    : url_(std::move(url)), where_(std::move(where)) {}

void Writer::insert(const JobRecord& r, std::chrono::milliseconds wait) {
  write(
      [r](pqxx::transaction_base& tx) {
        return Sql(
            "INSERT INTO jobs (id, status, problem, request, spec, idempotency_key,"
            " created_ms, work) VALUES",
            "(" + tx.quote(r.id) + ", " + tx.quote(std::string(name(r.status))) + ", " +
                tx.quote(std::string(name(r.problem))) + ", " + tx.quote(r.request) + ", " +
                tx.quote(r.spec) + ", " +
                (r.idempotency_key.empty() ? "NULL" : tx.quote(r.idempotency_key)) + ", " +
                std::to_string(r.created_ms) + ", " + work_or_null(r.work) + ")",
            // In the submission's transaction: idle workers on every node
            // wake once it commits (one NOTIFY per transaction however
            // many rows the group commit merged).
            std::string(" ON CONFLICT (id) DO NOTHING; NOTIFY ") + kWorkChannel);
      },
      wait);
}

std::exception_ptr Writer::unavailable() const {
  return std::make_exception_ptr(
      StoreUnavailable("the PostgreSQL database " + where_ + " is unreachable: " +
                       (last_error_.empty() ? std::string("no answer in time") : last_error_)));
}

void Writer::run(GroupCommit<Op>::Batch& batch) {
  auto backoff = std::chrono::milliseconds(50);
  bool down = false;
  for (;;) {
    // Writes whose callers stopped waiting fail now, before an attempt, so
    // that a write reported as failed is never committed later.
    const auto now = Clock::now();
    std::erase_if(batch, [&](auto& p) {
      if (!down || p.deadline > now) return false;
      GroupCommit<Op>::settle(p.done, unavailable());
      return true;
    });
    if (batch.empty()) return;

    // First the batch as one query (one transaction); if one op fails on
    // its own, the batch again with a savepoint per op, so that one failing
    // op (say, a duplicate idempotency key) does not undo the others.
    std::vector<std::exception_ptr> errors(batch.size());
    auto failed = [](const std::exception& e) {
      return std::make_exception_ptr(StoreError(std::string("postgresql: ") + e.what()));
    };
    try {
      if (!conn_) conn_ = std::make_unique<pqxx::connection>(url_);
      bool whole = true;
      try {
        pqxx::nontransaction tx(*conn_);
        std::vector<Sql> parts;
        parts.reserve(batch.size());
        for (auto& p : batch) parts.push_back(p.op(tx));
        tx.exec(batch_sql(parts));
      } catch (const std::exception& e) {
        if (transient(e)) throw;
        if (batch.size() == 1)
          errors[0] = failed(e);
        else
          whole = false;
      }
      if (!whole) {
        pqxx::work tx(*conn_);
        for (std::size_t k = 0; k < batch.size(); ++k) {
          try {
            pqxx::subtransaction sub(tx, "op");
            sub.exec(batch[k].op(sub).statement());
            sub.commit();
          } catch (const std::exception& e) {
            if (transient(e)) throw;
            errors[k] = failed(e);
          }
        }
        tx.commit();
      }
    } catch (const std::exception& e) {
      if (!transient(e)) {
        for (auto& p : batch) GroupCommit<Op>::settle(p.done, failed(e));
        return;
      }
      last_error_ = e.what();
      while (!last_error_.empty() && last_error_.back() == '\n') last_error_.pop_back();
      if (!down) spdlog::warn("store: PostgreSQL unreachable ({}); retrying", last_error_);
      down = true;
      conn_.reset();
      std::this_thread::sleep_for(backoff);
      backoff = std::min(backoff * 2, std::chrono::milliseconds(1000));
      commit_.absorb(batch);  // newcomers share the retry
      continue;
    }
    if (down) spdlog::info("store: PostgreSQL reachable again");
    last_error_.clear();
    for (std::size_t i = 0; i < batch.size(); ++i)
      GroupCommit<Op>::settle(batch[i].done, errors[i]);
    return;
  }
}

}  // namespace otoc::server::pg
