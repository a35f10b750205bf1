// otoc: the command-line face of the numerical core. Only dispatch lives here.
#include <cstdio>
#include <exception>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "otoc/codec/json_text.hpp"
#include "otoc/codec/provenance.hpp"
#include "otoc/memory.hpp"
#include "otoc/validate.hpp"

namespace {

constexpr const char* kUsage =
    R"(otoc - optimal control of evolutionary games with environmental feedback

usage: otoc COMMAND [ARGS]

commands:
  solve FILE|-       solve a control problem spec; print the result JSON
  simulate FILE|-    simulate uncontrolled (or fixed-control) dynamics
  regime FILE|-      classify a game (also: otoc regime --A0 R,S,T,P --theta X)
  presets            list the paper's presets
  preset NAME        print one preset's spec
  reproduce          solve the paper's presets and compare with its numbers
  bench              time the paper's presets (medians over several runs)
  sweep FILE|-       solve every point of a parameter sweep; one row per point
  sweep-merge FILES  join the outputs of sharded sweeps, checking every point

Run 'otoc COMMAND --help' for a command's options. Exit status: 0 success,
2 invalid input (one line on stderr naming the field), 1 any other failure.
)";

}  // namespace

int main(int argc, char** argv) {
  using namespace otoc::cli;
  otoc::keep_freed_memory();  // sweeps and benchmarks solve many problems in a row
  const std::map<std::string, int (*)(const Args&)> commands = {
      {"solve", cmd_solve},     {"simulate", cmd_simulate}, {"regime", cmd_regime},
      {"presets", cmd_presets}, {"preset", cmd_preset},     {"reproduce", cmd_reproduce},
      {"bench", cmd_bench},     {"sweep", cmd_sweep},       {"sweep-merge", cmd_sweep_merge}};
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h" ||
      std::string(argv[1]) == "help") {
    std::cout << kUsage;
    return argc < 2 ? 2 : 0;
  }
  if (std::string(argv[1]) == "--version") {
    std::cout << "otoc " << otoc::codec::version() << " (" << otoc::codec::commit() << ")\n";
    return 0;
  }
  const auto it = commands.find(argv[1]);
  if (it == commands.end()) {
    std::cerr << "otoc: unknown command '" << argv[1] << "' (see otoc --help)\n";
    return 2;
  }
  try {
    return it->second(Args(argv + 2, argv + argc));
  } catch (const otoc::InvalidSpec& e) {
    std::cerr << "otoc: invalid input: " << e.what() << "\n";
    return 2;
  } catch (const otoc::codec::JsonTextError& e) {
    std::cerr << "otoc: invalid JSON at " << (e.pointer().empty() ? "the top level" : e.pointer())
              << ": " << e.what() << "\n";
    return 2;
  } catch (const nlohmann::json::parse_error& e) {
    std::cerr << "otoc: invalid JSON: " << e.what() << "\n";
    return 2;
  } catch (const UsageError& e) {
    std::cerr << "otoc: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "otoc: " << e.what() << "\n";
    return 1;
  }
}
