// The SQLite implementation of the local engine's store: one file in WAL
// mode, written through the group commit (group_commit.hpp) in one
// transaction per batch, a savepoint per write, so each write is fsync'ed
// (synchronous=FULL) before its caller hears of it, and a burst of writes
// shares the fsyncs.
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <chrono>
#include <functional>
#include <mutex>

#include "group_commit.hpp"
#include "rows.hpp"
#include "sqlite_schema.hpp"
#include "sqlite_store.hpp"
#include "sqlite_util.hpp"

namespace otoc::server {

namespace {

using sqlite::exec;
using sqlite::Stmt;

class SqliteStore final : public Store {
 public:
  explicit SqliteStore(const std::filesystem::path& data_dir);
  ~SqliteStore() override;

  std::vector<JobRecord> load_all() override;
  void insert(const JobRecord&) override;
  void mark_running(const std::string& id, std::int64_t started_ms) override;
  void finish(const JobRecord&, const StoredResult& result) override;
  void requeue(const std::string& id) override;
  void annotate(const std::string& id, const JobAnnotation&) override;
  void remove(const std::vector<std::string>& ids) override;
  std::optional<StoredResult> result(const std::string& id) override;
  bool healthy() override;

  std::vector<SweepRecord> load_sweeps() override;
  std::vector<PointRecord> load_points(const std::string& sweep_id) override;
  std::optional<PointRecord> load_point(const std::string& sweep_id, std::size_t index) override;
  std::pair<std::size_t, std::size_t> point_counts(const std::string& sweep_id) override;
  void insert_sweep(const SweepRecord&) override;
  void update_sweep(const SweepRecord&, Committed committed) override;
  void insert_points(const std::string& sweep_id, std::vector<ChunkPoint>,
                     Committed committed) override;
  void remove_sweep(const std::string& id) override;
  std::optional<std::string> point_result(const std::string& sweep_id, std::size_t index) override;
  std::int64_t point_bytes(const std::string& sweep_id) override;
  std::map<std::size_t, int> chunk_attempts(const std::string& sweep_id) override;
  void claim_chunk(const std::string& sweep_id, std::size_t lo) override;
  void release_chunk(const std::string& sweep_id, std::size_t lo) override;
  void close() override { writer_->stop(); }

 private:
  using Op = std::function<void(sqlite3*)>;
  using Writer = GroupCommit<Op>;
  void run_batch(Writer::Batch&);  // on the writer thread

  int lock_fd_ = -1;        // flock on data_dir/otoc.lock: one server per store
  sqlite3* wdb_ = nullptr;  // writer thread only

  // Reads and health checks take a connection of their own (WAL lets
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

  // Nobody waits for queued writes (finished sweep points): a batch of only
  // those waits 5 ms for more, one fsync for them all.
  std::unique_ptr<Writer> writer_;
};

// A statement's columns as rows.hpp reads them.
struct Columns {
  sqlite::Stmt& q;
  std::string text(int i) const { return q.col_text(i); }
  std::int64_t integer(int i) const { return q.col_int(i); }
  double real(int i) const { return q.col_real(i); }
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
  file_ = data_dir / "otoc.db";
  try {
    wdb_ = sqlite::open(file_);
  } catch (...) {
    ::close(lock_fd_);
    throw;
  }
  try {
    exec(wdb_, "PRAGMA journal_mode=WAL");
    // FULL: a commit is on disk when it returns, so a 202 survives power loss
    // as well as kill -9. Group commit keeps this affordable.
    exec(wdb_, "PRAGMA synchronous=FULL");
    // After a checkpoint the log is cut back to this: one large write (a
    // keep = full point's result) does not leave the store that much
    // larger for good.
    exec(wdb_, "PRAGMA journal_size_limit=67108864");
    sqlite::migrate(wdb_, file_);
  } catch (...) {
    sqlite3_close(wdb_);
    ::close(lock_fd_);
    throw;
  }
  writer_ = std::make_unique<Writer>([this](Writer::Batch& b) { run_batch(b); },
                                     std::chrono::milliseconds(5));
}

SqliteStore::~SqliteStore() {
  writer_.reset();  // drains what is queued
  for (sqlite3* db : pool_) sqlite3_close(db);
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

// One transaction for the batch; a savepoint per op so that one failing op
// (say, a duplicate idempotency key) does not undo the others.
void SqliteStore::run_batch(Writer::Batch& batch) {
  std::vector<std::exception_ptr> errors(batch.size());
  try {
    exec(wdb_, "BEGIN IMMEDIATE");
    for (std::size_t i = 0; i < batch.size(); ++i) {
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
    for (auto& e : errors) e = std::current_exception();
  }
  for (std::size_t i = 0; i < batch.size(); ++i) Writer::settle(batch[i].done, errors[i]);
}

std::vector<JobRecord> SqliteStore::load_all() {
  Reader reader(*this);
  Stmt q(reader.db, (std::string("SELECT ") + kJobColumns + " FROM jobs ORDER BY id").c_str());
  std::vector<JobRecord> rows;
  while (q.step()) rows.push_back(job_from_row(Columns{q}));
  return rows;
}

void SqliteStore::insert(const JobRecord& r) {
  writer_->write([&r](sqlite3* db) {
    Stmt(db,
         "INSERT INTO jobs (id, status, problem, request, spec, idempotency_key, created_ms,"
         " work) VALUES (?, ?, ?, ?, ?, ?, ?, ?)")
        .text(r.id)
        .text(name(r.status))
        .text(name(r.problem))
        .text(r.request)
        .text(r.spec)
        .text(r.idempotency_key, true)
        .integer(r.created_ms)
        .real(r.work, true)
        .step();
  });
}

void SqliteStore::mark_running(const std::string& id, std::int64_t started_ms) {
  writer_->write([&](sqlite3* db) {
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
  writer_->write([&](sqlite3* db) {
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
  writer_->write([&](sqlite3* db) {
    Stmt(db, "UPDATE jobs SET status = ?, started_ms = NULL WHERE id = ?")
        .text(name(JobStatus::queued))
        .text(id)
        .step();
  });
}

void SqliteStore::annotate(const std::string& id, const JobAnnotation& a) {
  const std::string text = a.empty() ? "" : dump(to_json(a));
  writer_->write([&](sqlite3* db) {
    Stmt(db, "UPDATE jobs SET annotation = ? WHERE id = ?").text(text, true).text(id).step();
  });
}

void SqliteStore::remove(const std::vector<std::string>& ids) {
  if (ids.empty()) return;
  writer_->write([&](sqlite3* db) {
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
  Reader reader(*this);
  Stmt q(reader.db, (std::string("SELECT ") + kSweepColumns + " FROM sweeps ORDER BY id").c_str());
  std::vector<SweepRecord> rows;
  while (q.step()) rows.push_back(sweep_from_row(Columns{q}));
  return rows;
}

std::vector<PointRecord> SqliteStore::load_points(const std::string& sweep_id) {
  Reader reader(*this);
  Stmt q(reader.db, "SELECT idx, status, row FROM sweep_points WHERE sweep_id = ? ORDER BY idx");
  q.text(sweep_id);
  std::vector<PointRecord> rows;
  while (q.step())
    rows.push_back({static_cast<std::size_t>(q.col_int(0)), status_column(sweep_id, q.col_text(1)),
                    q.col_text(2)});
  return rows;
}

std::optional<PointRecord> SqliteStore::load_point(const std::string& sweep_id, std::size_t index) {
  Reader reader(*this);
  Stmt q(reader.db, "SELECT status, row FROM sweep_points WHERE sweep_id = ? AND idx = ?");
  q.text(sweep_id).integer(static_cast<std::int64_t>(index));
  if (!q.step()) return std::nullopt;
  return PointRecord{index, status_column(sweep_id, q.col_text(0)), q.col_text(1)};
}

std::pair<std::size_t, std::size_t> SqliteStore::point_counts(const std::string& sweep_id) {
  Reader reader(*this);
  Stmt q(reader.db,
         "SELECT coalesce(sum(status = 'succeeded'), 0), coalesce(sum(status <> 'succeeded'), 0)"
         " FROM sweep_points WHERE sweep_id = ?");
  q.text(sweep_id);
  q.step();
  return {static_cast<std::size_t>(q.col_int(0)), static_cast<std::size_t>(q.col_int(1))};
}

void SqliteStore::insert_sweep(const SweepRecord& r) {
  writer_->write([&r](sqlite3* db) {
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

void SqliteStore::update_sweep(const SweepRecord& r, Committed committed) {
  auto op = [r](sqlite3* db) {
    Stmt(db, "UPDATE sweeps SET status = ?, started_ms = ?, finished_ms = ? WHERE id = ?")
        .text(name(r.status))
        .integer(r.started_ms, true)
        .integer(r.finished_ms, true)
        .text(r.id)
        .step();
  };
  if (!committed) return writer_->write(std::move(op));
  writer_->write_async(std::move(op), std::move(committed));
}

void SqliteStore::insert_points(const std::string& sweep_id, std::vector<ChunkPoint> points,
                                Committed committed) {
  // The op outlives this call: it owns its texts.
  auto op = [sweep_id, points = std::move(points)](sqlite3* db) {
    for (const auto& p : points)
      Stmt(db,
           "INSERT OR REPLACE INTO sweep_points (sweep_id, idx, status, row, result)"
           " VALUES (?, ?, ?, ?, ?)")
          .text(sweep_id)
          .integer(static_cast<std::int64_t>(p.point.index))
          .text(name(p.point.status))
          .text(p.point.row)
          .text(p.result, true)
          .step();
  };
  writer_->write_async(std::move(op), std::move(committed));
}

void SqliteStore::remove_sweep(const std::string& id) {
  writer_->write([&](sqlite3* db) {
    Stmt(db, "DELETE FROM sweep_points WHERE sweep_id = ?").text(id).step();
    Stmt(db, "DELETE FROM sweep_chunks WHERE sweep_id = ?").text(id).step();
    Stmt(db, "DELETE FROM sweeps WHERE id = ?").text(id).step();
  });
}

std::optional<std::string> SqliteStore::point_result(const std::string& sweep_id,
                                                     std::size_t index) {
  Reader reader(*this);
  Stmt q(reader.db,
         "SELECT result FROM sweep_points WHERE sweep_id = ? AND idx = ? AND result IS NOT NULL");
  q.text(sweep_id).integer(static_cast<std::int64_t>(index));
  if (!q.step()) return std::nullopt;
  return q.col_text(0);
}

std::int64_t SqliteStore::point_bytes(const std::string& sweep_id) {
  Reader reader(*this);
  Stmt q(reader.db,
         "SELECT coalesce(sum(length(row) + coalesce(length(result), 0) + length(status) + 8"
         " + length(sweep_id)), 0) FROM sweep_points WHERE sweep_id = ?");
  q.text(sweep_id);
  q.step();
  return q.col_int(0);
}

std::map<std::size_t, int> SqliteStore::chunk_attempts(const std::string& sweep_id) {
  Reader reader(*this);
  Stmt q(reader.db, "SELECT lo, attempts FROM sweep_chunks WHERE sweep_id = ?");
  q.text(sweep_id);
  std::map<std::size_t, int> out;
  while (q.step()) out[static_cast<std::size_t>(q.col_int(0))] = static_cast<int>(q.col_int(1));
  return out;
}

void SqliteStore::claim_chunk(const std::string& sweep_id, std::size_t lo) {
  writer_->write([&](sqlite3* db) {
    Stmt(db,
         "INSERT INTO sweep_chunks (sweep_id, lo, attempts) VALUES (?, ?, 1)"
         " ON CONFLICT (sweep_id, lo) DO UPDATE SET attempts = attempts + 1")
        .text(sweep_id)
        .integer(static_cast<std::int64_t>(lo))
        .step();
  });
}

void SqliteStore::release_chunk(const std::string& sweep_id, std::size_t lo) {
  writer_->write_async(
      [sweep_id, lo](sqlite3* db) {
        Stmt(db,
             "UPDATE sweep_chunks SET attempts = max(attempts - 1, 0)"
             " WHERE sweep_id = ? AND lo = ?")
            .text(sweep_id)
            .integer(static_cast<std::int64_t>(lo))
            .step();
      },
      [](std::exception_ptr) {});
}

}  // namespace

std::unique_ptr<Store> open_sqlite_store(const std::filesystem::path& data_dir) {
  return std::make_unique<SqliteStore>(data_dir);
}

}  // namespace otoc::server
