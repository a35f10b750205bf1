// The otoc HTTP service as an object: store, job service and HTTP server,
// so main() and the tests start exactly the same thing.
#pragma once

#include <chrono>
#include <memory>

#include "otoc/server/config.hpp"

namespace otoc::server {

class App {
 public:
  // Opens (creates) the store in config.data_dir, re-queues unfinished jobs
  // and starts the workers. Throws on a store that cannot be opened.
  explicit App(Config config);
  ~App();  // shuts down with no grace if shutdown() was not called
  App(const App&) = delete;
  App& operator=(const App&) = delete;

  // Binds config.host:config.port (0 = any free port); returns the port.
  // Throws std::runtime_error when the address cannot be bound.
  int bind();
  // Serves until shutdown(); call from the thread that owns the server loop.
  void listen();
  // Stop accepting (connections and jobs), end event streams, let running
  // jobs finish within `grace`, leave the rest queued. Safe to call twice and
  // from any thread; listen() returns once connections are closed.
  void shutdown(std::chrono::milliseconds grace);
  void shutdown();  // with config.shutdown_grace

  const Config& config() const;
  int port() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace otoc::server
