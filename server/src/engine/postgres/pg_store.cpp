// The PostgreSQL implementation of the job store. As in the SQLite store,
// writes go through one writer thread that commits whatever is pending in
// one transaction (group commit), so a burst of submissions shares the
// commits; each caller returns once its write is committed. A write is SQL
// text with its values quoted, so that a batch goes to the server as one
// multi-statement query, which PostgreSQL runs as one transaction: one round
// trip and one commit for the whole batch. Reads use a small pool of
// connections of their own.
//
// A transient error (the connection lost, the server shutting down or
// starting up) fails the whole attempt: the writer reconnects with backoff
// and runs the batch again, together with whatever was queued meanwhile,
// until each write's deadline. Every write can be run twice (a commit whose
// outcome is unknown is retried): an insert of an id already there is no
// error, the updates set values.
#include "pg_store.hpp"

#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <functional>
#include <future>
#include <mutex>
#include <thread>

#include <spdlog/spdlog.h>
#include <pqxx/pqxx>

#include "pg_pool.hpp"
#include "pg_queue.hpp"
#include "pg_schema.hpp"

namespace otoc::server {

namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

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

// A text[] literal of ids (each quoted, so any text is safe).
std::string text_array(const std::vector<std::string>& items) {
  std::string out = "{";
  for (const auto& item : items) {
    if (out.size() > 1) out += ',';
    out += '"';
    for (char ch : item) {
      if (ch == '"' || ch == '\\') out += '\\';
      out += ch;
    }
    out += '"';
  }
  return out + "}";
}

// SQL literals of optional values: "" and 0 are NULL ("not yet", "none").
std::string text_or_null(pqxx::transaction_base& tx, const std::string& v) {
  return v.empty() ? "NULL" : tx.quote(v);
}
std::string int_or_null(std::int64_t v) { return v == 0 ? "NULL" : std::to_string(v); }
// A work estimate, exactly (as %.17g; always finite and positive when known).
std::string work_or_null(double v) {
  if (!(v > 0) || !std::isfinite(v)) return "NULL";
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", v);
  return text;
}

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

class PgStore final : public Store {
 public:
  PgStore(const std::string& url, PgStoreOptions options);
  ~PgStore() override;

  std::vector<JobRecord> load_all() override;
  void insert(const JobRecord&) override;
  void mark_running(const std::string& id, std::int64_t started_ms) override;
  void finish(const JobRecord&, const StoredResult& result) override;
  void requeue(const std::string& id) override;
  void remove(const std::vector<std::string>& ids) override;
  std::optional<StoredResult> result(const std::string& id) override;
  bool healthy() override;

  std::vector<SweepRecord> load_sweeps() override;
  std::vector<PointRecord> load_points(const std::string& sweep_id) override;
  void insert_sweep(const SweepRecord&) override;
  void update_sweep(const SweepRecord&) override;
  void update_sweep(SweepRecord, Committed committed) override;
  void finish_point(const std::string& sweep_id, PointRecord, std::string result_json,
                    Committed committed) override;
  void remove_sweep(const std::string& id) override;
  std::optional<std::string> point_result(const std::string& sweep_id, std::size_t index) override;
  std::int64_t point_bytes(const std::string& sweep_id) override;

 private:
  // A write: its SQL, values quoted with the transaction's quote().
  using Op = std::function<Sql(pqxx::transaction_base&)>;
  using Done = std::function<void(std::exception_ptr)>;
  enum class Caller { request, worker };  // which timeout a write waits

  struct Pending {
    Op op;
    Clock::time_point deadline;
    Done done;
  };

  // Queues a write; `done` runs on the writer thread once it is committed
  // (or has failed), and may queue writes but must not wait for one.
  void enqueue(Op op, Caller caller, Done done);
  void write(Op op, Caller caller);              // enqueue and wait
  void write_async(Op op, Committed committed);  // a worker's write; returns at once
  void writer_loop();
  void run_batch(std::deque<Pending>& batch);
  static void settle(Pending& p, std::exception_ptr error);
  void connect_writer();
  std::exception_ptr unavailable() const;

  template <typename F>
  auto read(F f) -> decltype(f(std::declval<pqxx::transaction_base&>()));

  const std::string url_;    // as given (libpq reads it)
  const std::string where_;  // without the password
  const PgStoreOptions options_;

  std::unique_ptr<pqxx::connection> writer_conn_;  // writer thread only
  std::string last_error_;                         // writer thread only

  pg::Pool readers_;  // the reads' connections

  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Pending> pending_;
  bool stop_ = false;
  std::thread writer_;
};

PgStore::PgStore(const std::string& url, PgStoreOptions options)
    : url_(pg::with_connect_timeout(url)),
      where_(redact_database_url(url)),
      options_(options),
      // Backoffs doubling without a cap: within the read timeout's second
      // they stay under it anyway.
      readers_(url_, where_, 4, std::chrono::milliseconds::max()) {
  try {
    writer_conn_ = std::make_unique<pqxx::connection>(url_);
  } catch (const std::exception& e) {
    throw StoreError("cannot connect to the PostgreSQL database " + where_ + ": " + e.what());
  }
  pg::migrate(*writer_conn_, where_);
  connect_writer();  // takes the node lock
  writer_ = std::thread([this] { writer_loop(); });
}

PgStore::~PgStore() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  writer_.join();  // what is queued is written (or times out) first
}

// Opens the writer's connection if it has none. Many nodes share the
// database (cluster.hpp): no lock keeps a second server out.
void PgStore::connect_writer() {
  if (!writer_conn_) writer_conn_ = std::make_unique<pqxx::connection>(url_);
}

std::exception_ptr PgStore::unavailable() const {
  return std::make_exception_ptr(
      StoreUnavailable("the PostgreSQL database " + where_ + " is unreachable: " +
                       (last_error_.empty() ? std::string("no answer in time") : last_error_)));
}

void PgStore::enqueue(Op op, Caller caller, Done done) {
  const auto wait = caller == Caller::request ? options_.request_timeout : options_.worker_timeout;
  {
    std::lock_guard lock(mu_);
    if (stop_) throw StoreError("store is closed");
    pending_.push_back({std::move(op), Clock::now() + wait, std::move(done)});
  }
  cv_.notify_one();
}

void PgStore::write_async(Op op, Committed committed) {
  {
    std::lock_guard lock(mu_);
    if (!stop_) {
      pending_.push_back(
          {std::move(op), Clock::now() + options_.worker_timeout, std::move(committed)});
      committed = nullptr;
    }
  }
  if (committed) {  // closed: the caller hears it as it would hear a failed commit
    committed(std::make_exception_ptr(StoreError("store is closed")));
    return;
  }
  cv_.notify_one();
}

void PgStore::write(Op op, Caller caller) {
  auto done = std::make_shared<std::promise<void>>();
  auto future = done->get_future();
  enqueue(std::move(op), caller, [done](std::exception_ptr e) {
    if (e)
      done->set_exception(e);
    else
      done->set_value();
  });
  future.get();  // rethrows the op's or the commit's error
}

void PgStore::writer_loop() {
  for (;;) {
    std::deque<Pending> batch;
    {
      std::unique_lock lock(mu_);
      cv_.wait(lock, [&] { return stop_ || !pending_.empty(); });
      if (pending_.empty()) return;  // stop_ and drained
      batch.swap(pending_);
    }
    run_batch(batch);
  }
}

// Tells a write's caller how it ended; a callback's own failure is its
// caller's, and the writer goes on.
void PgStore::settle(Pending& p, std::exception_ptr error) {
  try {
    p.done(std::move(error));
  } catch (...) {
  }
}

void PgStore::run_batch(std::deque<Pending>& batch) {
  auto backoff = std::chrono::milliseconds(50);
  bool down = false;
  for (;;) {
    // Writes whose callers stopped waiting fail now, before an attempt, so
    // that a write reported as failed is never committed later.
    const auto now = Clock::now();
    for (auto it = batch.begin(); it != batch.end();) {
      if (down && it->deadline <= now) {
        settle(*it, unavailable());
        it = batch.erase(it);
      } else {
        ++it;
      }
    }
    if (batch.empty()) return;

    // First the batch as one query (one transaction); if one op fails on
    // its own, the batch again with a savepoint per op, so that one failing
    // op (say, a duplicate idempotency key) does not undo the others.
    std::vector<std::exception_ptr> errors(batch.size());
    try {
      if (!writer_conn_) connect_writer();
      bool whole = true;
      try {
        pqxx::nontransaction tx(*writer_conn_);
        std::vector<Sql> parts;
        parts.reserve(batch.size());
        for (auto& p : batch) parts.push_back(p.op(tx));
        tx.exec(batch_sql(parts));
      } catch (const std::exception& e) {
        if (pg::transient(e)) throw;
        if (batch.size() == 1)
          errors[0] = std::make_exception_ptr(StoreError(std::string("postgresql: ") + e.what()));
        else
          whole = false;
      }
      if (!whole) {
        pqxx::work tx(*writer_conn_);
        for (std::size_t k = 0; k < batch.size(); ++k) {
          try {
            pqxx::subtransaction sub(tx, "op");
            sub.exec(batch[k].op(sub).statement());
            sub.commit();
          } catch (const std::exception& e) {
            if (pg::transient(e)) throw;
            errors[k] = std::make_exception_ptr(StoreError(std::string("postgresql: ") + e.what()));
          }
        }
        tx.commit();
      }
    } catch (const std::exception& e) {
      if (!pg::transient(e)) {
        auto error = std::make_exception_ptr(StoreError(std::string("postgresql: ") + e.what()));
        for (auto& p : batch) settle(p, error);
        return;
      }
      last_error_ = e.what();
      while (!last_error_.empty() && last_error_.back() == '\n') last_error_.pop_back();
      if (!down) spdlog::warn("store: PostgreSQL unreachable ({}); retrying", last_error_);
      down = true;
      writer_conn_.reset();
      std::this_thread::sleep_for(backoff);
      backoff = std::min(backoff * 2, std::chrono::milliseconds(1000));
      std::lock_guard lock(mu_);  // newcomers share the retry
      for (auto& p : pending_) batch.push_back(std::move(p));
      pending_.clear();
      continue;
    }
    if (down) spdlog::info("store: PostgreSQL reachable again");
    last_error_.clear();
    for (std::size_t i = 0; i < batch.size(); ++i) settle(batch[i], errors[i]);
    return;
  }
}

template <typename F>
auto PgStore::read(F f) -> decltype(f(std::declval<pqxx::transaction_base&>())) {
  return readers_.with_connection(Clock::now() + options_.read_timeout, [&](pqxx::connection& c) {
    pqxx::read_transaction tx(c);
    return f(tx);
  });
}

std::vector<JobRecord> PgStore::load_all() {
  return read([](pqxx::transaction_base& tx) {
    auto rows = tx.exec(std::string("SELECT ") + pg::kJobColumns + " FROM jobs ORDER BY id");
    std::vector<JobRecord> out;
    out.reserve(rows.size());
    for (const auto& row : rows) out.push_back(pg::job_from_row(row));
    return out;
  });
}

void PgStore::insert(const JobRecord& r) {
  write(
      [r](pqxx::transaction_base& tx) {
        return Sql(
            "INSERT INTO jobs (id, status, problem, request, spec, idempotency_key,"
            " created_ms, work) VALUES",
            "(" + tx.quote(r.id) + ", " + tx.quote(std::string(name(r.status))) + ", " +
                tx.quote(std::string(name(r.problem))) + ", " + tx.quote(r.request) + ", " +
                tx.quote(r.spec) + ", " + text_or_null(tx, r.idempotency_key) + ", " +
                std::to_string(r.created_ms) + ", " + work_or_null(r.work) + ")",
            // In the submission's transaction: idle workers on every node
            // wake once it commits (one NOTIFY per transaction however
            // many rows the group commit merged).
            std::string(" ON CONFLICT (id) DO NOTHING; NOTIFY ") + kWorkChannel);
      },
      Caller::request);
}

void PgStore::mark_running(const std::string& id, std::int64_t started_ms) {
  write(
      [id, started_ms](pqxx::transaction_base& tx) {
        return "UPDATE jobs SET status = " + tx.quote(std::string(name(JobStatus::running))) +
               ", started_ms = " + std::to_string(started_ms) +
               ", attempts = attempts + 1 WHERE id = " + tx.quote(id);
      },
      Caller::worker);
}

void PgStore::finish(const JobRecord& r, const StoredResult& stored) {
  std::string summary = r.summary ? dump(to_json(*r.summary)) : "";
  std::string error = r.error ? dump(to_json(*r.error)) : "";
  write(
      [id = r.id, status = std::string(name(r.status)), finished = r.finished_ms,
       restarts = r.restarts, summary = std::move(summary), error = std::move(error),
       stored](pqxx::transaction_base& tx) {
        const std::string control =
            stored.doc.empty()
                ? std::string("NULL")
                : tx.quote_raw(reinterpret_cast<const unsigned char*>(stored.u.data()),
                               stored.u.size() * sizeof(double));
        return "UPDATE jobs SET status = " + tx.quote(status) +
               ", finished_ms = " + int_or_null(finished) +
               ", summary = " + text_or_null(tx, summary) + ", error = " + text_or_null(tx, error) +
               ", restarts = " + std::to_string(restarts) +
               ", result = " + text_or_null(tx, stored.legacy) +
               ", solution = " + text_or_null(tx, stored.doc) + ", control = " + control +
               " WHERE id = " + tx.quote(id);
      },
      Caller::worker);
}

void PgStore::requeue(const std::string& id) {
  write(
      [id](pqxx::transaction_base& tx) {
        return "UPDATE jobs SET status = " + tx.quote(std::string(name(JobStatus::queued))) +
               ", started_ms = NULL WHERE id = " + tx.quote(id);
      },
      Caller::worker);
}

void PgStore::remove(const std::vector<std::string>& ids) {
  if (ids.empty()) return;
  write(
      [list = text_array(ids)](pqxx::transaction_base& tx) {
        return "DELETE FROM jobs WHERE id = ANY(" + tx.quote(list) + "::text[])";
      },
      Caller::request);
}

std::optional<StoredResult> PgStore::result(const std::string& id) {
  return read([&](pqxx::transaction_base& tx) -> std::optional<StoredResult> {
    auto rows = tx.exec_params(
        "SELECT coalesce(result, ''), coalesce(solution, ''), control FROM jobs"
        " WHERE id = $1 AND (result IS NOT NULL OR solution IS NOT NULL)",
        id);
    if (rows.empty()) return std::nullopt;
    StoredResult out{rows[0][0].as<std::string>(), rows[0][1].as<std::string>(), {}};
    if (!rows[0][2].is_null()) {
      const pqxx::binarystring bytes(rows[0][2]);
      out.u.resize(bytes.size() / sizeof(double));
      if (!out.u.empty()) std::memcpy(out.u.data(), bytes.data(), out.u.size() * sizeof(double));
    }
    return out;
  });
}

bool PgStore::healthy() {
  try {
    return read([](pqxx::transaction_base& tx) { return tx.exec1("SELECT 1")[0].as<int>() == 1; });
  } catch (const std::exception&) {
    return false;
  }
}

std::vector<SweepRecord> PgStore::load_sweeps() {
  return read([](pqxx::transaction_base& tx) {
    auto rows =
        tx.exec(std::string("SELECT ") + pg::kSweepColumns + " FROM sweeps s ORDER BY s.id");
    std::vector<SweepRecord> out;
    out.reserve(rows.size());
    for (const auto& row : rows) out.push_back(pg::sweep_from_row(row));
    return out;
  });
}

std::vector<PointRecord> PgStore::load_points(const std::string& sweep_id) {
  return read([&](pqxx::transaction_base& tx) {
    auto rows = tx.exec_params(
        "SELECT idx, status, row FROM sweep_points WHERE sweep_id = $1 ORDER BY idx", sweep_id);
    std::vector<PointRecord> out;
    out.reserve(rows.size());
    for (const auto& row : rows)
      out.push_back({static_cast<std::size_t>(row[0].as<std::int64_t>()),
                     pg::status_column(sweep_id, row[1].as<std::string>()),
                     row[2].as<std::string>()});
    return out;
  });
}

void PgStore::insert_sweep(const SweepRecord& r) {
  write(
      [r](pqxx::transaction_base& tx) {
        return "INSERT INTO sweeps (id, status, request, document, idempotency_key, created_ms,"
               " points) VALUES (" +
               tx.quote(r.id) + ", " + tx.quote(std::string(name(r.status))) + ", " +
               tx.quote(r.request) + ", " + tx.quote(r.document) + ", " +
               text_or_null(tx, r.idempotency_key) + ", " + std::to_string(r.created_ms) + ", " +
               std::to_string(r.points) + ") ON CONFLICT (id) DO NOTHING";
      },
      Caller::request);
}

Sql update_sweep_sql(pqxx::transaction_base& tx, const SweepRecord& r) {
  return "UPDATE sweeps SET status = " + tx.quote(std::string(name(r.status))) +
         ", started_ms = " + int_or_null(r.started_ms) +
         ", finished_ms = " + int_or_null(r.finished_ms) + " WHERE id = " + tx.quote(r.id);
}

void PgStore::update_sweep(const SweepRecord& r) {
  write([r](pqxx::transaction_base& tx) { return update_sweep_sql(tx, r); }, Caller::worker);
}

void PgStore::update_sweep(SweepRecord r, Committed committed) {
  write_async([r = std::move(r)](pqxx::transaction_base& tx) { return update_sweep_sql(tx, r); },
              std::move(committed));
}

void PgStore::finish_point(const std::string& sweep_id, PointRecord p, std::string result_json,
                           Committed committed) {
  write_async(
      [sweep_id, index = p.index, status = std::string(name(p.status)), row = std::move(p.row),
       result = std::move(result_json)](pqxx::transaction_base& tx) {
        return Sql("INSERT INTO sweep_points (sweep_id, idx, status, row, result) VALUES",
                   "(" + tx.quote(sweep_id) + ", " + std::to_string(index) + ", " +
                       tx.quote(status) + ", " + tx.quote(row) + ", " + text_or_null(tx, result) +
                       ")",
                   " ON CONFLICT (sweep_id, idx) DO UPDATE SET status = excluded.status,"
                   " row = excluded.row, result = excluded.result");
      },
      std::move(committed));
}

void PgStore::remove_sweep(const std::string& id) {
  write(
      [id](pqxx::transaction_base& tx) {
        return "DELETE FROM sweep_points WHERE sweep_id = " + tx.quote(id) +
               "; DELETE FROM sweeps WHERE id = " + tx.quote(id);
      },
      Caller::request);
}

std::optional<std::string> PgStore::point_result(const std::string& sweep_id, std::size_t index) {
  return read([&](pqxx::transaction_base& tx) -> std::optional<std::string> {
    auto rows = tx.exec_params(
        "SELECT result FROM sweep_points WHERE sweep_id = $1 AND idx = $2 AND result IS NOT NULL",
        sweep_id, static_cast<std::int64_t>(index));
    if (rows.empty()) return std::nullopt;
    return rows[0][0].as<std::string>();
  });
}

std::int64_t PgStore::point_bytes(const std::string& sweep_id) {
  return read([&](pqxx::transaction_base& tx) {
    // As the SQLite store counts: characters of the texts, 8 for the index.
    return tx
        .exec_params1(
            "SELECT coalesce(sum(length(row) + coalesce(length(result), 0) + length(status) + 8"
            " + length(sweep_id)), 0)::bigint FROM sweep_points WHERE sweep_id = $1",
            sweep_id)[0]
        .as<std::int64_t>();
  });
}

}  // namespace

namespace pg {

const char* const kJobColumns =
    "id, status, problem, request, spec, coalesce(idempotency_key, ''),"
    " created_ms, coalesce(started_ms, 0), coalesce(finished_ms, 0), coalesce(summary, ''),"
    " coalesce(error, ''), attempts, restarts";

JobStatus status_column(const std::string& id, const std::string& text) {
  return read_column(id, "status", text, [](const std::string& t) {
    if (auto v = parse_job_status(t)) return *v;
    throw std::invalid_argument("'" + t + "' is not one of " + job_status_names());
  });
}

JobRecord job_from_row(const pqxx::row& row, int f) {
  JobRecord r;
  r.id = row[f].as<std::string>();
  r.status = status_column(r.id, row[f + 1].as<std::string>());
  r.problem = read_column(r.id, "problem", row[f + 2].as<std::string>(), [](const std::string& s) {
    if (auto v = parse_problem_kind(s)) return *v;
    throw std::invalid_argument("'" + s + "' is not a problem");
  });
  r.request = row[f + 3].as<std::string>();
  r.spec = row[f + 4].as<std::string>();
  r.idempotency_key = row[f + 5].as<std::string>();
  r.created_ms = row[f + 6].as<std::int64_t>();
  r.started_ms = row[f + 7].as<std::int64_t>();
  r.finished_ms = row[f + 8].as<std::int64_t>();
  if (auto text = row[f + 9].as<std::string>(); !text.empty())
    r.summary = read_column(r.id, "summary", text,
                            [](const std::string& s) { return summary_from_json(json::parse(s)); });
  if (auto text = row[f + 10].as<std::string>(); !text.empty())
    r.error = read_column(r.id, "error", text,
                          [](const std::string& s) { return error_from_json(json::parse(s)); });
  r.attempts = row[f + 11].as<int>();
  r.restarts = row[f + 12].as<int>();
  return r;
}

const char* const kSweepColumns =
    "s.id, s.status, s.request, s.document, coalesce(s.idempotency_key, ''), s.created_ms,"
    " coalesce(s.started_ms, 0), coalesce(s.finished_ms, 0), s.points";

SweepRecord sweep_from_row(const pqxx::row& row, int f) {
  SweepRecord r;
  r.id = row[f].as<std::string>();
  r.status = status_column(r.id, row[f + 1].as<std::string>());
  r.request = row[f + 2].as<std::string>();
  r.document = row[f + 3].as<std::string>();
  r.idempotency_key = row[f + 4].as<std::string>();
  r.created_ms = row[f + 5].as<std::int64_t>();
  r.started_ms = row[f + 6].as<std::int64_t>();
  r.finished_ms = row[f + 7].as<std::int64_t>();
  r.points = static_cast<std::size_t>(row[f + 8].as<std::int64_t>());
  return r;
}

}  // namespace pg

std::string redact_database_url(const std::string& url) {
  const auto scheme = url.find("://");
  if (scheme == std::string::npos) return url;
  const auto at = url.find('@', scheme + 3);
  if (at == std::string::npos) return url;
  const auto colon = url.find(':', scheme + 3);
  if (colon == std::string::npos || colon > at) return url;
  return url.substr(0, colon + 1) + "***" + url.substr(at);
}

std::unique_ptr<Store> open_pg_store(const std::string& url, PgStoreOptions options) {
  return std::make_unique<PgStore>(url, options);
}

}  // namespace otoc::server
