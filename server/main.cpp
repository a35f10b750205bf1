// otoc-server: reads the configuration, starts the app, prints the URL, and
// turns SIGTERM/SIGINT into a graceful shutdown. Everything else is in the library.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <thread>

#include <unistd.h>

#include <spdlog/spdlog.h>

#include "otoc/memory.hpp"
#include "otoc/server/app.hpp"
#include "otoc/server/config.hpp"
#include "otoc/server/logging.hpp"

int main(int argc, char** argv) {
  using namespace otoc::server;
  // Block the signals before any thread exists (the log flusher is one), so
  // every thread inherits the mask and only the waiter below receives them.
  // A shell starts background jobs with SIGINT ignored, and an ignored
  // signal never reaches sigwait: take the default disposition back first.
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::signal(SIGPIPE, SIG_IGN);  // a client that hangs up must not kill the server
  otoc::keep_freed_memory();      // a worker reuses the last job's buffers
  Config config;
  try {
    config = parse_config(argc, argv, [](const char* name) { return std::getenv(name); });
  } catch (const HelpRequested& h) {
    std::cout << h.what();
    return 0;
  } catch (const ConfigError& e) {
    std::cerr << "otoc-server: " << e.what() << "\n";
    return 2;
  }
  setup_logging(config.log_level, config.log_format);

  try {
    App app(config);
    int port = app.bind();
    std::atomic<bool> signalled{false};
    std::thread waiter([&] {
      int sig = 0;
      sigwait(&signals, &sig);
      signalled = true;
      spdlog::info("received {}", sig == SIGTERM ? "SIGTERM" : "SIGINT");
      app.shutdown();
    });
    std::cout << "otoc-server listening on http://" << config.host << ":" << port << std::endl;
    spdlog::info("listening on http://{}:{} (data {}, static {}, {} worker(s), queue {}{})",
                 config.host, port, config.data_dir, config.static_dir, config.workers,
                 config.queue_size, config.api_token.empty() ? "" : ", token required");
    app.listen();
    if (!signalled) kill(getpid(), SIGTERM);  // the accept loop failed: still shut down cleanly
    // listen() returns only after shutdown() stopped the server; the waiter
    // is then finishing the jobs' grace period.
    waiter.join();
    spdlog::info("stopped");
    spdlog::default_logger()->flush();
    spdlog::shutdown();
    return 0;
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    spdlog::default_logger()->flush();
    spdlog::shutdown();
    return 1;
  }
}
