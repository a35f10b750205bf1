// The SQLite implementation of the job store: one file in WAL mode. Writes
// go through one writer thread that commits whatever is pending in a single
// transaction (group commit), so each write is fsync'ed (synchronous=FULL)
// before its caller returns, and a burst of submissions shares the fsyncs.
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <future>
#include <mutex>
#include <thread>

#include "sqlite_schema.hpp"
#include "sqlite_store.hpp"
#include "sqlite_util.hpp"

namespace otoc::server {

namespace {

using nlohmann::json;
using sqlite::exec;
using sqlite::Stmt;

// A column this version cannot read means the file was not written by an
// otoc-server of its schema: say which job and column rather than guess.
template <typename Parse>
auto read_column(const std::string& id, const char* column, const std::string& text, Parse parse) {
  try {
    return parse(text);
  } catch (const std::exception& e) {
    throw StoreError("job " + id + ": the stored " + column + " is not readable (" + e.what() +
                     "); the database is damaged or was written by another program");
  }
}

JobStatus status_column(const std::string& id, const std::string& s) {
  return read_column(id, "status", s, [](const std::string& t) {
    if (auto v = parse_job_status(t)) return *v;
    throw std::invalid_argument("'" + t + "' is not one of " + job_status_names());
  });
}

class SqliteStore final : public Store {
 public:
  explicit SqliteStore(const std::filesystem::path& data_dir);
  ~SqliteStore() override;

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
  using Op = std::function<void(sqlite3*)>;
  void write(Op op);
  void write_async(Op op, Committed committed);  // returns at once
  void writer_loop();

  int lock_fd_ = -1;        // flock on data_dir/otoc.lock: one server per store
  sqlite3* wdb_ = nullptr;  // writer thread only
  sqlite3* rdb_ = nullptr;  // readers, under read_mu_
  std::mutex read_mu_;

  // Job reads and health checks take a connection of their own (WAL lets
  // readers run side by side), so a large result being read holds up
  // nothing else. Connections are kept for reuse, a few at most.
  std::filesystem::path file_;
  std::mutex pool_mu_;
  std::vector<sqlite3*> pool_;
  struct Reader {
    SqliteStore& store;
    sqlite3* db;
    explicit Reader(SqliteStore& s) : store(s), db(s.acquire()) {}
    ~Reader() { store.release(db); }
    Reader(const Reader&) = delete;
    Reader& operator=(const Reader&) = delete;
  };
  sqlite3* acquire();
  void release(sqlite3*);

  struct Pending {
    Op op;
    std::promise<void> done;
    Committed committed;  // set for an asynchronous write: called instead
  };
  static constexpr auto kCoalesce = std::chrono::milliseconds(5);
  static constexpr std::size_t kCoalesceMax = 256;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Pending> pending_;
  bool stop_ = false;
  std::thread writer_;
};

SqliteStore::SqliteStore(const std::filesystem::path& data_dir) {
  std::filesystem::create_directories(data_dir);
  // Two servers on one store would both re-queue and run the same jobs.
  auto lock_file = data_dir / "otoc.lock";
  lock_fd_ = ::open(lock_file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock_fd_ < 0 || ::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    if (lock_fd_ >= 0) ::close(lock_fd_);
    throw StoreError("data directory " + data_dir.string() + " is in use by another otoc-server (" +
                     lock_file.string() + " is locked)");
  }
  auto file = data_dir / "otoc.db";
  file_ = file;
  try {
    wdb_ = sqlite::open(file);
  } catch (...) {
    ::close(lock_fd_);
    throw;
  }
  try {
    exec(wdb_, "PRAGMA journal_mode=WAL");
    // FULL: a commit is on disk when it returns, so a 202 survives power loss
    // as well as kill -9. Group commit keeps this affordable.
    exec(wdb_, "PRAGMA synchronous=FULL");
    sqlite::migrate(wdb_, file);
    rdb_ = sqlite::open(file);
  } catch (...) {
    sqlite3_close(wdb_);
    ::close(lock_fd_);
    throw;
  }
  writer_ = std::thread([this] { writer_loop(); });
}

SqliteStore::~SqliteStore() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  writer_.join();
  for (sqlite3* db : pool_) sqlite3_close(db);
  sqlite3_close(rdb_);
  sqlite3_close(wdb_);
  ::close(lock_fd_);  // releases the flock
}

sqlite3* SqliteStore::acquire() {
  {
    std::lock_guard lock(pool_mu_);
    if (!pool_.empty()) {
      sqlite3* db = pool_.back();
      pool_.pop_back();
      return db;
    }
  }
  return sqlite::open(file_);
}

void SqliteStore::release(sqlite3* db) {
  constexpr std::size_t kKept = 8;
  {
    std::lock_guard lock(pool_mu_);
    if (pool_.size() < kKept) {
      pool_.push_back(db);
      return;
    }
  }
  sqlite3_close(db);
}

void SqliteStore::write(Op op) {
  std::future<void> done;
  {
    std::lock_guard lock(mu_);
    if (stop_) throw StoreError("store is closed");
    pending_.push_back({std::move(op), {}, nullptr});
    done = pending_.back().done.get_future();
  }
  cv_.notify_one();
  done.get();  // rethrows the op's or the commit's error
}

void SqliteStore::write_async(Op op, Committed committed) {
  bool wake = false;
  {
    std::lock_guard lock(mu_);
    if (!stop_) {
      // The writer needs waking for the first write of a batch only (later
      // ones join it when its coalescing wait ends) or a full batch: each
      // wake-up could take the core from the worker calling this.
      wake = pending_.empty() || pending_.size() + 1 >= kCoalesceMax;
      pending_.push_back({std::move(op), {}, std::move(committed)});
      op = nullptr;
    }
  }
  if (op) {  // closed: the caller hears it as it would hear a failed commit
    committed(std::make_exception_ptr(StoreError("store is closed")));
    return;
  }
  if (wake) cv_.notify_one();
}

void SqliteStore::writer_loop() {
  for (;;) {
    std::deque<Pending> batch;
    {
      std::unique_lock lock(mu_);
      cv_.wait(lock, [&] { return stop_ || !pending_.empty(); });
      if (pending_.empty()) return;  // stop_ and drained
      // Nobody waits for queued writes (finished sweep points): let a few
      // more join for up to kCoalesce, one fsync for them all, unless a
      // write somebody waits for arrives.
      auto only_queued = [&] {
        for (const auto& p : pending_)
          if (!p.committed) return false;
        return true;
      };
      if (!stop_ && only_queued())
        cv_.wait_for(lock, kCoalesce, [&] {
          return stop_ || pending_.size() >= kCoalesceMax || !pending_.back().committed;
        });
      batch.swap(pending_);
    }
    // One transaction for the batch; a savepoint per op so that one failing
    // op (say, a duplicate idempotency key) does not undo the others.
    std::vector<std::exception_ptr> errors(batch.size());
    try {
      exec(wdb_, "BEGIN IMMEDIATE");
      for (size_t i = 0; i < batch.size(); ++i) {
        exec(wdb_, "SAVEPOINT op");
        try {
          batch[i].op(wdb_);
          exec(wdb_, "RELEASE op");
        } catch (...) {
          errors[i] = std::current_exception();
          exec(wdb_, "ROLLBACK TO op");
          exec(wdb_, "RELEASE op");
        }
      }
      exec(wdb_, "COMMIT");
    } catch (...) {
      sqlite3_exec(wdb_, "ROLLBACK", nullptr, nullptr, nullptr);
      auto commit_error = std::current_exception();
      for (auto& e : errors) e = commit_error;
    }
    for (size_t i = 0; i < batch.size(); ++i) {
      if (batch[i].committed) {
        try {
          batch[i].committed(errors[i]);
        } catch (...) {  // a callback's own failure is its caller's; the writer goes on
        }
      } else if (errors[i])
        batch[i].done.set_exception(errors[i]);
      else
        batch[i].done.set_value();
    }
  }
}

std::vector<JobRecord> SqliteStore::load_all() {
  Reader reader(*this);
  Stmt q(reader.db,
         "SELECT id, status, problem, request, spec, idempotency_key, created_ms,"
         " started_ms, finished_ms, summary, error, attempts, restarts FROM jobs ORDER BY id");
  std::vector<JobRecord> rows;
  while (q.step()) {
    JobRecord r;
    r.id = q.col_text(0);
    r.status = status_column(r.id, q.col_text(1));
    r.problem = read_column(r.id, "problem", q.col_text(2), [](const std::string& s) {
      if (auto v = parse_problem_kind(s)) return *v;
      throw std::invalid_argument("'" + s + "' is not a problem");
    });
    r.request = q.col_text(3);
    r.spec = q.col_text(4);
    r.idempotency_key = q.col_text(5);
    r.created_ms = q.col_int(6);
    r.started_ms = q.col_int(7);
    r.finished_ms = q.col_int(8);
    if (auto text = q.col_text(9); !text.empty())
      r.summary = read_column(r.id, "summary", text, [](const std::string& s) {
        return summary_from_json(json::parse(s));
      });
    if (auto text = q.col_text(10); !text.empty())
      r.error = read_column(r.id, "error", text,
                            [](const std::string& s) { return error_from_json(json::parse(s)); });
    r.attempts = int(q.col_int(11));
    r.restarts = int(q.col_int(12));
    rows.push_back(std::move(r));
  }
  return rows;
}

void SqliteStore::insert(const JobRecord& r) {
  write([&r](sqlite3* db) {
    Stmt(db,
         "INSERT INTO jobs (id, status, problem, request, spec, idempotency_key, created_ms)"
         " VALUES (?, ?, ?, ?, ?, ?, ?)")
        .text(r.id)
        .text(name(r.status))
        .text(name(r.problem))
        .text(r.request)
        .text(r.spec)
        .text(r.idempotency_key, true)
        .integer(r.created_ms)
        .step();
  });
}

void SqliteStore::mark_running(const std::string& id, std::int64_t started_ms) {
  write([&](sqlite3* db) {
    Stmt(db, "UPDATE jobs SET status = ?, started_ms = ?, attempts = attempts + 1 WHERE id = ?")
        .text(name(JobStatus::running))
        .integer(started_ms)
        .text(id)
        .step();
  });
}

void SqliteStore::finish(const JobRecord& r, const StoredResult& result) {
  const std::string summary = r.summary ? dump(to_json(*r.summary)) : "";
  const std::string error = r.error ? dump(to_json(*r.error)) : "";
  write([&](sqlite3* db) {
    Stmt(db,
         "UPDATE jobs SET status = ?, finished_ms = ?, summary = ?, error = ?, restarts = ?,"
         " result = ?, solution = ?, control = ? WHERE id = ?")
        .text(name(r.status))
        .integer(r.finished_ms, true)
        .text(summary, true)
        .text(error, true)
        .integer(r.restarts)
        .text(result.legacy, true)
        .text(result.doc, true)
        .doubles(result.u, result.doc.empty())
        .text(r.id)
        .step();
  });
}

void SqliteStore::requeue(const std::string& id) {
  write([&](sqlite3* db) {
    Stmt(db, "UPDATE jobs SET status = ?, started_ms = NULL WHERE id = ?")
        .text(name(JobStatus::queued))
        .text(id)
        .step();
  });
}

void SqliteStore::remove(const std::vector<std::string>& ids) {
  if (ids.empty()) return;
  write([&](sqlite3* db) {
    for (const auto& id : ids) Stmt(db, "DELETE FROM jobs WHERE id = ?").text(id).step();
  });
}

std::optional<StoredResult> SqliteStore::result(const std::string& id) {
  Reader reader(*this);
  Stmt q(reader.db,
         "SELECT result, solution, control FROM jobs WHERE id = ?"
         " AND (result IS NOT NULL OR solution IS NOT NULL)");
  q.text(id);
  if (!q.step()) return std::nullopt;
  return StoredResult{q.col_text(0), q.col_text(1), q.col_doubles(2)};
}

bool SqliteStore::healthy() {
  try {
    Reader reader(*this);
    Stmt q(reader.db, "SELECT 1 FROM jobs LIMIT 1");
    q.step();
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

std::vector<SweepRecord> SqliteStore::load_sweeps() {
  std::lock_guard lock(read_mu_);
  Stmt q(rdb_,
         "SELECT id, status, request, document, idempotency_key, created_ms, started_ms,"
         " finished_ms, points FROM sweeps ORDER BY id");
  std::vector<SweepRecord> rows;
  while (q.step()) {
    SweepRecord r;
    r.id = q.col_text(0);
    r.status = status_column(r.id, q.col_text(1));
    r.request = q.col_text(2);
    r.document = q.col_text(3);
    r.idempotency_key = q.col_text(4);
    r.created_ms = q.col_int(5);
    r.started_ms = q.col_int(6);
    r.finished_ms = q.col_int(7);
    r.points = static_cast<std::size_t>(q.col_int(8));
    rows.push_back(std::move(r));
  }
  return rows;
}

std::vector<PointRecord> SqliteStore::load_points(const std::string& sweep_id) {
  std::lock_guard lock(read_mu_);
  Stmt q(rdb_, "SELECT idx, status, row FROM sweep_points WHERE sweep_id = ? ORDER BY idx");
  q.text(sweep_id);
  std::vector<PointRecord> rows;
  while (q.step())
    rows.push_back({static_cast<std::size_t>(q.col_int(0)), status_column(sweep_id, q.col_text(1)),
                    q.col_text(2)});
  return rows;
}

void SqliteStore::insert_sweep(const SweepRecord& r) {
  write([&r](sqlite3* db) {
    Stmt(db,
         "INSERT INTO sweeps (id, status, request, document, idempotency_key, created_ms, points)"
         " VALUES (?, ?, ?, ?, ?, ?, ?)")
        .text(r.id)
        .text(name(r.status))
        .text(r.request)
        .text(r.document)
        .text(r.idempotency_key, true)
        .integer(r.created_ms)
        .integer(static_cast<std::int64_t>(r.points))
        .step();
  });
}

void update_sweep_row(sqlite3* db, const SweepRecord& r) {
  Stmt(db, "UPDATE sweeps SET status = ?, started_ms = ?, finished_ms = ? WHERE id = ?")
      .text(name(r.status))
      .integer(r.started_ms, true)
      .integer(r.finished_ms, true)
      .text(r.id)
      .step();
}

void SqliteStore::update_sweep(const SweepRecord& r) {
  write([&r](sqlite3* db) { update_sweep_row(db, r); });
}

void SqliteStore::update_sweep(SweepRecord r, Committed committed) {
  write_async([r = std::move(r)](sqlite3* db) { update_sweep_row(db, r); }, std::move(committed));
}

void SqliteStore::finish_point(const std::string& sweep_id, PointRecord p, std::string result_json,
                               Committed committed) {
  // The op outlives this call: it owns its texts.
  auto op = [sweep_id, p = std::move(p), result_json = std::move(result_json)](sqlite3* db) {
    Stmt(db,
         "INSERT OR REPLACE INTO sweep_points (sweep_id, idx, status, row, result)"
         " VALUES (?, ?, ?, ?, ?)")
        .text(sweep_id)
        .integer(static_cast<std::int64_t>(p.index))
        .text(name(p.status))
        .text(p.row)
        .text(result_json, true)
        .step();
  };
  write_async(std::move(op), std::move(committed));
}

void SqliteStore::remove_sweep(const std::string& id) {
  write([&](sqlite3* db) {
    Stmt(db, "DELETE FROM sweep_points WHERE sweep_id = ?").text(id).step();
    Stmt(db, "DELETE FROM sweeps WHERE id = ?").text(id).step();
  });
}

std::optional<std::string> SqliteStore::point_result(const std::string& sweep_id,
                                                     std::size_t index) {
  std::lock_guard lock(read_mu_);
  Stmt q(rdb_,
         "SELECT result FROM sweep_points WHERE sweep_id = ? AND idx = ? AND result IS NOT NULL");
  q.text(sweep_id).integer(static_cast<std::int64_t>(index));
  if (!q.step()) return std::nullopt;
  return q.col_text(0);
}

std::int64_t SqliteStore::point_bytes(const std::string& sweep_id) {
  std::lock_guard lock(read_mu_);
  Stmt q(rdb_,
         "SELECT coalesce(sum(length(row) + coalesce(length(result), 0) + length(status) + 8"
         " + length(sweep_id)), 0) FROM sweep_points WHERE sweep_id = ?");
  q.text(sweep_id);
  q.step();
  return q.col_int(0);
}

}  // namespace

std::unique_ptr<Store> open_sqlite_store(const std::filesystem::path& data_dir) {
  return std::make_unique<SqliteStore>(data_dir);
}

}  // namespace otoc::server
