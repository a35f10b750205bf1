// Test support for the PostgreSQL store: the cluster the CTest fixture
// started (tests/support/pg_cluster.sh, its directory in OTOC_TEST_PG_DIR),
// a fresh database per test on it, and clusters of a test's own for the
// tests that stop or restart PostgreSQL.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace test::pg {

// postgresql://... of the fixture's cluster (its `otoc` database). Fails
// the test, saying why, when the fixture did not run.
std::string admin_url();
// The URL of the same server with another database name.
std::string with_database(const std::string& url, const std::string& database);
// A new empty database on the fixture's cluster; its URL.
std::string fresh_database();
// The database named after `dir` (created the first time): a store
// "reopened" on the same directory finds the same database.
std::string database_for(const std::filesystem::path& dir);

// Runs SQL on `url`; each row of the last statement as text ("" for NULL).
std::vector<std::vector<std::string>> query(const std::string& url, const std::string& sql);

// A cluster of the test's own in a fresh directory under /tmp (readable by
// the postgres user when the tests run as root); stopped and removed at the end.
class Cluster {
 public:
  Cluster();
  ~Cluster();
  Cluster(const Cluster&) = delete;
  Cluster& operator=(const Cluster&) = delete;
  const std::string& url() const { return url_; }
  void stop();
  void start();    // again, on the same port
  void restart();  // pg_ctl restart

 private:
  void run(const std::string& command);
  std::filesystem::path dir_;
  std::string url_;
};

}  // namespace test::pg
