#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>

#include <csignal>

#include "otoc/server/logging.hpp"

int main(int argc, char** argv) {
  std::signal(SIGPIPE, SIG_IGN);  // as the server binary does
  // Quiet unless a test fails: only warnings and errors reach stderr.
  otoc::server::setup_logging("warn", "text");
  doctest::Context ctx(argc, argv);
  return ctx.run();
}
