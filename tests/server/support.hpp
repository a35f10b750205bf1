// Test support: a real otoc-server App on an ephemeral port, run in a thread
// and torn down by RAII, the server binary as a child process, plus small
// JSON-over-HTTP helpers.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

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

// Records every response `c` receives (with OTOC_TEST_RESPONSES_DIR, one
// JSON line each), for the check that holds them to openapi.json
// (validate_responses.py). The test servers' clients do it already.
void record_responses(httplib::Client& c);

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

// The otoc-server binary (OTOC_SERVER_BIN) as a child process, so that a
// test can kill it with kill -9: `args` after the binary's name (with
// --port 0), stderr appended to `log`. The port is read from the first line
// it prints; the process is killed (-9) on destruction if still running.
// With OTOC_TEST_IMAGE set to an image (docker/tests/behaviour), the server is
// that image's otoc-server in a container instead: on the host network, as
// this process's user, with the directory of `log` (where the tests keep
// the data and static directories) mounted at the same path; kill9, signal
// and terminate go through docker kill and docker stop.
class ServerProcess {
 public:
  // `in_child` runs in the child before the exec (limits, a user);
  // `executable` is this build's otoc-server unless given.
  ServerProcess(const std::vector<std::string>& args, const std::filesystem::path& log,
                const std::function<void()>& in_child = {},
                const std::filesystem::path& executable = OTOC_SERVER_BIN);
  ~ServerProcess();
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  int port() const { return port_; }
  pid_t pid() const { return pid_; }
  // The server's own process (in a container, its PID 1 as the host sees it,
  // not the docker client's), for reading its CPU time.
  pid_t server_pid() const;
  void kill9();
  void signal(int sig);
  // Sends SIGTERM and returns the exit status (-1 if it did not exit in time);
  // `cpu`, when given, receives the CPU seconds the process used in all (NaN
  // in a container, whose process is not this one's child).
  int terminate(std::chrono::seconds timeout, double* cpu = nullptr);
  // A client of it, with a read timeout of 20 s.
  std::unique_ptr<httplib::Client> client() const;

 private:
  int read_port();
  std::string container_;  // its name, with OTOC_TEST_IMAGE
  pid_t pid_ = -1;
  int out_ = -1;
  int port_ = 0;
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

// Waits until process `pid` has used `seconds` more CPU than when called (a
// solve's progress where the API shows none, as a sweep point's iterates);
// false after `timeout`.
bool wait_cpu(pid_t pid, double seconds, std::chrono::seconds timeout);
// The CPU seconds (user and system) process `pid` has used so far.
double cpu_seconds(pid_t pid);
// Whether the machine runs more than it has cores (the load average of the
// last minute): a wall-clock bound of a second is then a bound on the
// scheduler's share, not on the code; a bound on CPU time holds either way.
bool oversubscribed();

}  // namespace test
