#include "support.hpp"

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>

#include <doctest/doctest.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

namespace test {

namespace {

// Bodies past this are recorded by size only: a few full results of long
// horizons, which the check needs no more of than the smaller ones.
constexpr std::size_t kRecordedBodyMax = 4 << 20;

void record(const httplib::Request& req, const httplib::Response& res) {
#ifdef OTOC_TEST_RESPONSES_DIR
  static std::mutex mu;
  static std::ofstream out;
  std::lock_guard lock(mu);
  if (!out.is_open()) {
    std::filesystem::create_directories(OTOC_TEST_RESPONSES_DIR);
    out.open(std::filesystem::path(OTOC_TEST_RESPONSES_DIR) /
                 ("responses-" + std::to_string(::getpid()) + ".jsonl"),
             std::ios::app);
  }
  const auto q = req.path.find('?');
  json line = {{"method", req.method},
               {"path", req.path.substr(0, q)},
               {"query", q == std::string::npos ? "" : req.path.substr(q + 1)},
               {"status", res.status},
               {"content_type", res.get_header_value("Content-Type")},
               {"content_encoding", res.get_header_value("Content-Encoding")},
               {"test", doctest::getContextOptions()->currentTest
                            ? doctest::getContextOptions()->currentTest->m_name
                            : ""}};
  if (res.body.size() <= kRecordedBodyMax)
    line["body"] = res.body;
  else
    line["body_bytes"] = res.body.size();
  out << line.dump(-1, ' ', false, json::error_handler_t::replace) << '\n';
  out.flush();
#else
  (void)req;
  (void)res;
#endif
}

}  // namespace

void record_responses(httplib::Client& c) { c.set_logger(record); }

TempDir::TempDir() {
  static std::atomic<int> counter{0};
  std::random_device rd;
  path = std::filesystem::temp_directory_path() /
         ("otoc-server-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + "-" +
          std::to_string(rd() % 100000));
  std::filesystem::create_directories(path);
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path, ec);
}

otoc::server::Config test_config(const std::filesystem::path& root) {
  otoc::server::Config c;
  c.port = 0;
  c.data_dir = (root / "data").string();
  c.static_dir = (root / "static").string();
  c.workers = 2;
  c.http_threads = 16;
  c.retention_count = 0;
  c.shutdown_grace = 0;
  // A static tree like the dashboard's, and a file next to it that must stay unreachable.
  std::filesystem::create_directories(root / "static" / "node_modules" / "uplot" / "dist");
  std::ofstream(root / "static" / "index.html") << "<!doctype html><title>otoc</title>\n";
  std::ofstream(root / "static" / "node_modules" / "uplot" / "dist" / "uPlot.iife.min.js")
      << "var uPlot = 1;\n";
  std::ofstream(root / "secret.txt") << "not for the web\n";
  return c;
}

TestServer::TestServer(const std::function<void(otoc::server::Config&)>& tweak)
    : owned_(std::make_unique<TempDir>()), root_(owned_->path) {
  start(tweak);
}

TestServer::TestServer(const std::filesystem::path& root,
                       const std::function<void(otoc::server::Config&)>& tweak)
    : root_(root) {
  start(tweak);
}

void TestServer::start(const std::function<void(otoc::server::Config&)>& tweak) {
  auto config = test_config(root_);
  if (tweak) tweak(config);
  app_ = std::make_unique<otoc::server::App>(config);
  port_ = app_->bind();
  thread_ = std::thread([this] { app_->listen(); });
  client_ = std::make_unique<httplib::Client>("127.0.0.1", port_);
  record_responses(*client_);
  client_->set_read_timeout(20);
  client_->set_connection_timeout(5);
}

void TestServer::stop(std::chrono::milliseconds grace) {
  if (!app_) return;
  app_->shutdown(grace);
  if (thread_.joinable()) thread_.join();
  app_.reset();
}

TestServer::~TestServer() { stop(); }

namespace {

// Runs `docker ARGS...` to its end, its output discarded; its exit status.
int docker(std::vector<std::string> args) {
  args.insert(args.begin(), "docker");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::dup2(null, 2);
    ::execvp(argv[0], argv.data());
    ::_exit(127);
  }
  int status = 0;
  if (pid < 0 || ::waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

ServerProcess::ServerProcess(const std::vector<std::string>& args, const std::filesystem::path& log,
                             const std::function<void()>& in_child,
                             const std::filesystem::path& executable) {
  std::vector<std::string> argv_text = {executable.string()};
  if (const char* image = std::getenv("OTOC_TEST_IMAGE"); image && *image) {
    static std::atomic<int> counter{0};
    container_ = "otoc-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
    const auto dir = std::filesystem::absolute(log).parent_path().string();
    // The image listens on every interface; on the host network that would be the host's.
    const auto user = std::to_string(::getuid()) + ":" + std::to_string(::getgid());
    argv_text = {"docker",
                 "run",
                 "--rm",
                 "--name=" + container_,
                 "--network=host",
                 "--user=" + user,
                 "--env=OTOC_HOST=127.0.0.1",
                 "--volume=" + dir + ":" + dir,
                 image};
  }
  argv_text.insert(argv_text.end(), args.begin(), args.end());
  int out[2];
  REQUIRE(::pipe(out) == 0);
  pid_ = ::fork();
  REQUIRE(pid_ >= 0);
  if (pid_ == 0) {
    ::dup2(out[1], 1);
    int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) ::dup2(fd, 2);
    ::close(out[0]);
    ::close(out[1]);
    if (in_child) in_child();
    std::vector<char*> argv;
    for (auto& a : argv_text) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execvp(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(out[1]);
  out_ = out[0];
  port_ = read_port();
}

ServerProcess::~ServerProcess() {
  if (pid_ > 0) {
    // The docker client's end is not the container's: that one goes first.
    if (!container_.empty()) docker({"kill", "--signal", "KILL", container_});
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
  }
  if (out_ >= 0) ::close(out_);
}

void ServerProcess::kill9() {
  if (!container_.empty())
    docker({"kill", "--signal", "KILL", container_});
  else
    ::kill(pid_, SIGKILL);
  ::waitpid(pid_, nullptr, 0);
  pid_ = -1;
}

void ServerProcess::signal(int sig) {
  if (!container_.empty())
    docker({"kill", "--signal", std::to_string(sig), container_});
  else
    ::kill(pid_, sig);
}

int ServerProcess::terminate(std::chrono::seconds timeout, double* cpu) {
  if (cpu) *cpu = std::numeric_limits<double>::quiet_NaN();
  // docker stop: SIGTERM to the server as the container's PID 1, SIGKILL after the timeout.
  if (!container_.empty())
    docker({"stop", "--time", std::to_string(timeout.count()), container_});
  else
    ::kill(pid_, SIGTERM);
  auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    int status = 0;
    struct rusage use {};
    if (::wait4(pid_, &status, WNOHANG, &use) == pid_) {
      if (cpu && container_.empty())
        *cpu = double(use.ru_utime.tv_sec + use.ru_stime.tv_sec) +
               1e-6 * double(use.ru_utime.tv_usec + use.ru_stime.tv_usec);
      pid_ = -1;
      return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return -1;
}

pid_t ServerProcess::server_pid() const {
  if (container_.empty()) return pid_;
  const std::string command = "docker inspect --format '{{.State.Pid}}' " + container_;
  FILE* out = ::popen(command.c_str(), "r");
  REQUIRE_MESSAGE(out, "cannot run " << command);
  long pid = -1;
  const int got = std::fscanf(out, "%ld", &pid);
  ::pclose(out);
  REQUIRE_MESSAGE(got == 1, command << " named no process");
  return pid_t(pid);
}

std::unique_ptr<httplib::Client> ServerProcess::client() const {
  auto c = std::make_unique<httplib::Client>("127.0.0.1", port_);
  record_responses(*c);
  c->set_read_timeout(20);
  return c;
}

// The one line scripts rely on: "otoc-server listening on http://HOST:PORT".
// Within 20 s: a starvation bound (a loaded machine starts a binary slowly).
int ServerProcess::read_port() {
  std::string line;
  auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (line.find('\n') == std::string::npos && std::chrono::steady_clock::now() < deadline) {
    pollfd p{out_, POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    char buf[256];
    auto n = ::read(out_, buf, sizeof buf);
    if (n <= 0) break;
    line.append(buf, size_t(n));
  }
  const std::string prefix = "otoc-server listening on http://127.0.0.1:";
  REQUIRE_MESSAGE(line.rfind(prefix, 0) == 0, "unexpected first line: " << line);
  return std::stoi(line.substr(prefix.size()));
}

json quick_spec(const std::string& preset, int iterations) {
  return {{"preset", preset}, {"overrides", {{"solver", {{"iterations", iterations}}}}}};
}

// About 50 ms per iteration on the development machine, climbing for some
// 100 iterations before the line search stalls: a job that is reliably
// "running" for a few seconds. The coarse dt keeps its result small, so
// storing it after a cancel is quick.
// Long by construction, not by the machine's speed: at dt = 0.1 this spec
// stalled at k = 120 after 1.3 s on a quiet machine. At dt = 0.01 and an Armijo
// alpha of 1e-300 each of its iterations takes about 0.1 s and it runs for
// minutes, within --max-work (3e5 intervals x 3e4 iterations).
json long_spec() {
  return {
      {"preset", "fig2a"},
      {"overrides",
       {{"horizon", 3000}, {"solver", {{"iterations", 30000}, {"dt", 0.01}, {"alpha", 1e-300}}}}}};
}

httplib::Result post_json(httplib::Client& c, const std::string& path, const json& body,
                          const httplib::Headers& headers) {
  auto res = c.Post(path.c_str(), headers, body.dump(), "application/json");
  REQUIRE_MESSAGE(res, "no response to POST " << path);
  return res;
}

json body_of(const httplib::Result& res) {
  REQUIRE(res);
  return json::parse(res->body);
}

std::string submit(httplib::Client& c, const json& body) {
  auto res = post_json(c, "/api/v1/jobs", body);
  REQUIRE_MESSAGE(res->status == 202, res->body);
  return body_of(res)["id"].get<std::string>();
}

double cpu_seconds(pid_t pid) {  // utime + stime, fields 14 and 15 of /proc/PID/stat
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat((std::istreambuf_iterator<char>(in)), {});
  std::istringstream rest(stat.substr(stat.rfind(')') + 2));
  std::string field;
  double ticks = 0;
  for (int i = 3; i <= 15 && rest >> field; ++i)
    if (i >= 14) ticks += std::stod(field);
  return ticks / double(::sysconf(_SC_CLK_TCK));
}

bool oversubscribed() {
  std::ifstream in("/proc/loadavg");
  double load = 0;
  in >> load;
  return load > double(std::thread::hardware_concurrency());
}

bool wait_cpu(pid_t pid, double seconds, std::chrono::seconds timeout) {
  const double until = cpu_seconds(pid) + seconds;
  for (const auto end = std::chrono::steady_clock::now() + timeout;
       std::chrono::steady_clock::now() < end;) {
    if (cpu_seconds(pid) >= until) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

bool is_finished(const json& job) {
  auto s = job["status"].get<std::string>();
  return s == "succeeded" || s == "failed" || s == "cancelled";
}

json wait_job(httplib::Client& c, const std::string& id,
              const std::function<bool(const json&)>& pred, std::chrono::milliseconds timeout) {
  auto deadline = std::chrono::steady_clock::now() + timeout;
  json last;
  while (std::chrono::steady_clock::now() < deadline) {
    auto res = c.Get(("/api/v1/jobs/" + id).c_str());
    REQUIRE(res);
    if (res->status == 200) {
      last = json::parse(res->body);
      if (pred(last)) return last;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  FAIL("job " << id << " did not reach the expected state; last: " << last.dump());
  return last;
}

}  // namespace test
