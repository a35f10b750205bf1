#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>

#include <csignal>
#include <cstdlib>

#include "otoc/server/logging.hpp"

int main(int argc, char** argv) {
  std::signal(SIGPIPE, SIG_IGN);  // as the server binary does
  // Quiet unless a test fails: only warnings and errors reach stderr
  // (OTOC_TEST_LOG_LEVEL=info shows every request and job transition).
  const char* level = std::getenv("OTOC_TEST_LOG_LEVEL");
  otoc::server::setup_logging(level ? level : "warn", "text");
  doctest::Context ctx(argc, argv);
  return ctx.run();
}
