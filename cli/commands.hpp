// Subcommands of the otoc tool. Each returns the process exit status:
// 0 success, 2 invalid input (one line on stderr naming the field), 1 otherwise.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace otoc::cli {

using Args = std::vector<std::string>;

// Bad usage or input: main() prints it on one line and exits with status 2.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

int cmd_solve(const Args&);
int cmd_simulate(const Args&);
int cmd_regime(const Args&);
int cmd_presets(const Args&);
int cmd_preset(const Args&);
int cmd_reproduce(const Args&);
int cmd_bench(const Args&);
int cmd_sweep(const Args&);
int cmd_sweep_merge(const Args&);

// The JSON document in `path` ("-" reads standard input); UsageError if unreadable.
nlohmann::json read_json(const std::string& path);

// True (after printing `text`) when args ask for help.
bool wants_help(const Args& args, const char* text);

}  // namespace otoc::cli
