#include "store.hpp"

#include <fcntl.h>
#include <sqlite3.h>
#include <sys/file.h>
#include <unistd.h>

#include <stdexcept>

namespace otoc::server {
namespace {

class SqlError : public std::runtime_error {
  using std::runtime_error::runtime_error;
};

void check(sqlite3* db, int rc, const char* what) {
  if (rc != SQLITE_OK && rc != SQLITE_DONE && rc != SQLITE_ROW)
    throw SqlError(std::string("sqlite ") + what + ": " + sqlite3_errmsg(db));
}

void exec(sqlite3* db, const char* sql) {
  char* msg = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &msg) != SQLITE_OK) {
    std::string text = msg ? msg : "unknown error";
    sqlite3_free(msg);
    throw SqlError(std::string("sqlite: ") + text + " in: " + sql);
  }
}

// A prepared statement with positional binds; text "" and integer 0 bind NULL
// where the column is optional, matching JobRow's "not yet" convention.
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

 private:
  sqlite3* db_;
  sqlite3_stmt* st_ = nullptr;
  int n_ = 0;
};

sqlite3* open_db(const std::filesystem::path& file) {
  sqlite3* db = nullptr;
  int rc = sqlite3_open_v2(
      file.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    std::string msg = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close(db);
    throw SqlError("cannot open " + file.string() + ": " + msg);
  }
  sqlite3_busy_timeout(db, 5000);
  return db;
}

}  // namespace

Store::Store(const std::filesystem::path& data_dir) {
  std::filesystem::create_directories(data_dir);
  // Two servers on one store would both re-queue and run the same jobs.
  auto lock_file = data_dir / "otoc.lock";
  lock_fd_ = ::open(lock_file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock_fd_ < 0 || ::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    if (lock_fd_ >= 0) ::close(lock_fd_);
    throw SqlError("data directory " + data_dir.string() + " is in use by another otoc-server (" +
                   lock_file.string() + " is locked)");
  }
  auto file = data_dir / "otoc.db";
  try {
    wdb_ = open_db(file);
  } catch (...) {
    ::close(lock_fd_);
    throw;
  }
  try {
    exec(wdb_, "PRAGMA journal_mode=WAL");
    // FULL: a commit is on disk when it returns, so a 202 survives power loss
    // as well as kill -9. Group commit keeps this affordable.
    exec(wdb_, "PRAGMA synchronous=FULL");
    exec(wdb_,
         "CREATE TABLE IF NOT EXISTS jobs ("
         " id TEXT PRIMARY KEY,"
         " status TEXT NOT NULL,"
         " problem TEXT NOT NULL,"
         " request TEXT NOT NULL,"
         " spec TEXT NOT NULL,"
         " idempotency_key TEXT UNIQUE,"
         " created_ms INTEGER NOT NULL,"
         " started_ms INTEGER,"
         " finished_ms INTEGER,"
         " summary TEXT,"
         " error TEXT,"
         " attempts INTEGER NOT NULL DEFAULT 0,"
         " result TEXT)");
    rdb_ = open_db(file);
  } catch (...) {
    sqlite3_close(wdb_);
    ::close(lock_fd_);
    throw;
  }
  writer_ = std::thread([this] { writer_loop(); });
}

Store::~Store() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  writer_.join();
  sqlite3_close(rdb_);
  sqlite3_close(wdb_);
  ::close(lock_fd_);  // releases the flock
}

void Store::write(Op op) {
  std::future<void> done;
  {
    std::lock_guard lock(mu_);
    if (stop_) throw SqlError("store is closed");
    pending_.push_back({std::move(op), {}});
    done = pending_.back().done.get_future();
  }
  cv_.notify_one();
  done.get();  // rethrows the op's or the commit's error
}

void Store::writer_loop() {
  for (;;) {
    std::deque<Pending> batch;
    {
      std::unique_lock lock(mu_);
      cv_.wait(lock, [&] { return stop_ || !pending_.empty(); });
      if (pending_.empty()) return;  // stop_ and drained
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
      if (errors[i])
        batch[i].done.set_exception(errors[i]);
      else
        batch[i].done.set_value();
    }
  }
}

std::vector<JobRow> Store::load_all() {
  std::lock_guard lock(read_mu_);
  Stmt q(rdb_,
         "SELECT id, status, problem, request, spec, idempotency_key, created_ms,"
         " started_ms, finished_ms, summary, error, attempts FROM jobs ORDER BY id");
  std::vector<JobRow> rows;
  while (q.step()) {
    JobRow r;
    r.id = q.col_text(0);
    r.status = q.col_text(1);
    r.problem = q.col_text(2);
    r.request = q.col_text(3);
    r.spec = q.col_text(4);
    r.idempotency_key = q.col_text(5);
    r.created_ms = q.col_int(6);
    r.started_ms = q.col_int(7);
    r.finished_ms = q.col_int(8);
    r.summary = q.col_text(9);
    r.error = q.col_text(10);
    r.attempts = int(q.col_int(11));
    rows.push_back(std::move(r));
  }
  return rows;
}

void Store::insert(const JobRow& r) {
  write([&r](sqlite3* db) {
    Stmt(db,
         "INSERT INTO jobs (id, status, problem, request, spec, idempotency_key, created_ms)"
         " VALUES (?, ?, ?, ?, ?, ?, ?)")
        .text(r.id)
        .text(r.status)
        .text(r.problem)
        .text(r.request)
        .text(r.spec)
        .text(r.idempotency_key, true)
        .integer(r.created_ms)
        .step();
  });
}

void Store::mark_running(const std::string& id, std::int64_t started_ms) {
  write([&](sqlite3* db) {
    Stmt(db,
         "UPDATE jobs SET status = 'running', started_ms = ?, attempts = attempts + 1 WHERE id = ?")
        .integer(started_ms)
        .text(id)
        .step();
  });
}

void Store::finish(const JobRow& r, const std::string& result_json) {
  write([&](sqlite3* db) {
    Stmt(db,
         "UPDATE jobs SET status = ?, finished_ms = ?, summary = ?, error = ?, result = ?"
         " WHERE id = ?")
        .text(r.status)
        .integer(r.finished_ms, true)
        .text(r.summary, true)
        .text(r.error, true)
        .text(result_json, true)
        .text(r.id)
        .step();
  });
}

void Store::requeue(const std::string& id) {
  write([&](sqlite3* db) {
    Stmt(db, "UPDATE jobs SET status = 'queued', started_ms = NULL WHERE id = ?").text(id).step();
  });
}

void Store::remove(const std::vector<std::string>& ids) {
  if (ids.empty()) return;
  write([&](sqlite3* db) {
    for (const auto& id : ids) Stmt(db, "DELETE FROM jobs WHERE id = ?").text(id).step();
  });
}

std::optional<std::string> Store::result(const std::string& id) {
  std::lock_guard lock(read_mu_);
  Stmt q(rdb_, "SELECT result FROM jobs WHERE id = ? AND result IS NOT NULL");
  q.text(id);
  if (!q.step()) return std::nullopt;
  return q.col_text(0);
}

bool Store::healthy() {
  try {
    std::lock_guard lock(read_mu_);
    Stmt q(rdb_, "SELECT count(*) FROM jobs");
    return q.step();
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace otoc::server
