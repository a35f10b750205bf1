// Test support: a real otoc-server App on an ephemeral port, run in a thread
// and torn down by RAII, plus small JSON-over-HTTP helpers.
#pragma once

#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include <httplib.h>
#include <nlohmann/json.hpp>

#include "otoc/server/app.hpp"
#include "otoc/server/config.hpp"

namespace test {

using nlohmann::json;

// A fresh directory under the system temp dir, removed on destruction.
struct TempDir {
  std::filesystem::path path;
  TempDir();
  ~TempDir();
};

// Config for a test server: temp data dir, a tiny static dir, port 0, quiet.
otoc::server::Config test_config(const std::filesystem::path& root);

class TestServer {
 public:
  explicit TestServer(const std::function<void(otoc::server::Config&)>& tweak = {});
  // Reuses another server's data directory (restart tests).
  TestServer(const std::filesystem::path& root,
             const std::function<void(otoc::server::Config&)>& tweak);
  ~TestServer();

  httplib::Client& http() { return *client_; }
  int port() const { return port_; }
  const std::filesystem::path& root() const { return root_; }
  void stop(std::chrono::milliseconds grace = std::chrono::milliseconds(0));

 private:
  void start(const std::function<void(otoc::server::Config&)>& tweak);
  std::unique_ptr<TempDir> owned_;
  std::filesystem::path root_;
  std::unique_ptr<otoc::server::App> app_;
  std::thread thread_;
  int port_ = 0;
  std::unique_ptr<httplib::Client> client_;
};

// Specs: a quick solve of each problem, and one that runs until cancelled.
json quick_spec(const std::string& preset, int iterations);
json long_spec();

// POST JSON; returns the response (never null: fails the test instead).
httplib::Result post_json(httplib::Client&, const std::string& path, const json& body,
                          const httplib::Headers& headers = {});
json body_of(const httplib::Result&);

// Submit a spec and return the job id (checks the 202).
std::string submit(httplib::Client&, const json& body);
// Poll GET /jobs/{id} until pred(status body) or the timeout; returns the last body.
json wait_job(httplib::Client&, const std::string& id, const std::function<bool(const json&)>& pred,
              std::chrono::milliseconds timeout = std::chrono::seconds(20));
bool is_finished(const json& job);

}  // namespace test
