#include "pg_support.hpp"

#include <atomic>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <random>
#include <sstream>

#include <doctest/doctest.h>
#include <unistd.h>
#include <pqxx/pqxx>

namespace test::pg {

namespace {

std::string read_line(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);
  return line;
}

std::string unique_name(const std::string& prefix) {
  static std::atomic<int> counter{0};
  std::random_device rd;
  return prefix + std::to_string(::getpid()) + "_" + std::to_string(counter++) + "_" +
         std::to_string(rd() % 100000);
}

void create_database(const std::string& name) {
  pqxx::connection c(admin_url());
  pqxx::nontransaction tx(c);
  if (tx.exec_params("SELECT 1 FROM pg_database WHERE datname = $1", name).empty())
    tx.exec("CREATE DATABASE " + tx.quote_name(name));
}

}  // namespace

std::string admin_url() {
  const char* dir = std::getenv("OTOC_TEST_PG_DIR");
  REQUIRE_MESSAGE(dir,
                  "OTOC_TEST_PG_DIR is not set: run these tests through ctest, whose "
                  "fixture starts PostgreSQL (tests/support/pg_cluster.sh start DIR)");
  const std::string url = read_line(std::filesystem::path(dir) / "url");
  REQUIRE_MESSAGE(url.rfind("postgresql://", 0) == 0,
                  "no PostgreSQL URL in " << dir << "/url: did pg_cluster.sh start fail?");
  return url;
}

std::string with_database(const std::string& url, const std::string& database) {
  const auto slash = url.rfind('/');
  return url.substr(0, slash + 1) + database;
}

std::string fresh_database() {
  const std::string name = unique_name("t_");
  create_database(name);
  return with_database(admin_url(), name);
}

std::string database_for(const std::filesystem::path& dir) {
  std::ostringstream name;
  name << "d_" << std::hex << std::hash<std::string>{}(dir.string());
  create_database(name.str());
  return with_database(admin_url(), name.str());
}

std::vector<std::vector<std::string>> query(const std::string& url, const std::string& sql) {
  pqxx::connection c(url);
  pqxx::nontransaction tx(c);
  std::vector<std::vector<std::string>> out;
  for (const auto& row : tx.exec(sql)) {
    std::vector<std::string> cells;
    for (const auto& field : row) cells.emplace_back(field.is_null() ? "" : field.c_str());
    out.push_back(std::move(cells));
  }
  return out;
}

Cluster::Cluster() : dir_(std::filesystem::path("/tmp") / unique_name("otoc-pg-test-")) {
  run("start");
  url_ = read_line(dir_ / "url");
  REQUIRE(url_.rfind("postgresql://", 0) == 0);
}

Cluster::~Cluster() {
  const std::string cmd = std::string(OTOC_PG_CLUSTER) + " stop " + dir_.string() + " 2>&1";
  (void)std::system(cmd.c_str());
  std::error_code ec;
  std::filesystem::remove_all(dir_, ec);
}

void Cluster::stop() { run("stop"); }
void Cluster::start() { run("start"); }
void Cluster::restart() { run("restart"); }

void Cluster::run(const std::string& command) {
  const std::string cmd =
      std::string(OTOC_PG_CLUSTER) + " " + command + " " + dir_.string() + " >/dev/null";
  const int rc = std::system(cmd.c_str());
  REQUIRE_MESSAGE(rc == 0, "pg_cluster.sh " << command << " " << dir_ << " failed (" << rc << ")");
}

}  // namespace test::pg
