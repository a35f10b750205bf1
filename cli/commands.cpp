#include "commands.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <iterator>
#include <sstream>

#include "otoc/codec/codec.hpp"
#include "otoc/codec/json_text.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/solver.hpp"

namespace otoc::cli {
namespace {

using nlohmann::json;

struct Output {
  bool pretty = false;
  void print(const json& j) const { std::cout << (pretty ? j.dump(2) : j.dump()) << "\n"; }
};

// Parses "FILE|- [--pretty]" (and "--progress" where `progress` is given);
// returns the file argument.
std::string file_argument(const Args& args, Output& out, bool* progress = nullptr) {
  std::string file;
  for (const auto& a : args) {
    if (a == "--pretty") {
      out.pretty = true;
    } else if (progress && a == "--progress") {
      *progress = true;
    } else if (a.size() > 1 && a[0] == '-') {
      throw UsageError("unknown option '" + a + "'");
    } else if (!file.empty()) {
      throw UsageError("expected one FILE, got '" + file + "' and '" + a + "'");
    } else {
      file = a;
    }
  }
  if (file.empty()) throw UsageError("missing FILE (use - for standard input)");
  return file;
}

Payoffs parse_payoffs(const std::string& flag, const std::string& text) {
  std::vector<double> v;
  std::stringstream s(text);
  std::string item;
  while (std::getline(s, item, ',')) {
    try {
      std::size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw UsageError(flag + ": '" + item + "' is not a number");
    }
  }
  if (v.size() != 4) throw UsageError(flag + " takes four numbers R,S,T,P");
  return {v[0], v[1], v[2], v[3]};
}

double parse_number(const std::string& flag, const std::string& text) {
  try {
    std::size_t used = 0;
    const double d = std::stod(text, &used);
    if (used == text.size()) return d;
  } catch (const std::exception&) {
  }
  throw UsageError(flag + ": '" + text + "' is not a number");
}

}  // namespace

// The server's strict reader: duplicate keys, nesting past 64 levels,
// bytes after the value and out-of-range numbers are refused, naming where.
nlohmann::json read_json(const std::string& path) {
  std::ostringstream text;
  if (path == "-") {
    text << std::cin.rdbuf();
  } else {
    std::ifstream in(path, std::ios::binary);
    if (!in) {
      // A preset's name where a file was meant: say how to get its spec.
      if (find_preset(path))
        throw UsageError("cannot read '" + path +
                         "': no such file; the preset's spec is `otoc preset " + path + "`");
      throw UsageError("cannot read '" + path + "'");
    }
    text << in.rdbuf();
  }
  return codec::parse_json_text(text.str());
}

bool wants_help(const Args& args, const char* text) {
  for (const auto& a : args)
    if (a == "--help" || a == "-h") {
      std::cout << text;
      return true;
    }
  return false;
}

// The sensitivities as a table on standard error, the largest |elasticity|
// first (those without one, p or J being 0, last).
static void print_sensitivities(const SolveResult& r) {
  std::vector<Sensitivity> rows = r.sensitivities;
  std::stable_sort(rows.begin(), rows.end(), [](const Sensitivity& a, const Sensitivity& b) {
    const double ea = a.elasticity ? std::abs(*a.elasticity) : -1;
    const double eb = b.elasticity ? std::abs(*b.elasticity) : -1;
    return ea > eb;
  });
  std::fprintf(stderr, "sensitivities of the %s (J %.10g)\n%-16s %14s %14s %14s\n",
               name(r.sensitivities_of), r.J, "parameter", "value", "dJ", "elasticity");
  for (const Sensitivity& s : rows) {
    char e[32] = "-";
    if (s.elasticity) std::snprintf(e, sizeof e, "%.6g", *s.elasticity);
    std::fprintf(stderr, "%-16s %14.6g %14.6g %14s\n", codec::parameter_pointer(s.parameter),
                 s.value, s.dJ, e);
  }
}

int cmd_solve(const Args& args) {
  if (wants_help(args, R"(usage: otoc solve FILE|- [--pretty] [--progress] [--sensitivities]

Solves the control problem in FILE (a JSON problem spec, SPEC section 5, or
{"preset": NAME, "overrides": {...}}; - reads standard input) and prints the
result JSON on standard output, with the spec as solved (every default filled
in) under "spec" and its SHA-256 as "spec_sha256". solver.method chooses Algorithm 1
("hill_climb", the default) or L-BFGS-B on the exact gradient ("lbfgsb", with
solver.lbfgsb: memory, gradient_tolerance, f_tolerance, max_evaluations);
solver.starts (a list of initial guesses) solves each, solver.threads at a time
(0: one per hardware thread), and returns the best J with every start listed.
  --pretty     indent the JSON
  --progress   print one line per iteration (k, J, Theta, step) on standard error,
               or per finished start of a multi-start solve
  --sensitivities  also return dJ/dp and the elasticity of every model parameter
               (solver.sensitivities; docs/sensitivities.md); with --progress, a
               table of them, the largest |elasticity| first, on standard error
The result's warnings (a stiff grid, J's rounding near the corners of the state
box, a restart in logit coordinates) are in its "warnings" and also printed on
standard error, one "otoc: warning:" line each.
)"))
    return 0;
  Output out;
  bool progress = false;
  Args rest;
  bool sensitivities = false;
  for (const auto& a : args) {
    if (a == "--sensitivities")
      sensitivities = true;
    else
      rest.push_back(a);
  }
  ProblemSpec spec = codec::parse_problem(read_json(file_argument(rest, out, &progress)));
  if (sensitivities) spec.solver.sensitivities = true;
  SolveHooks hooks;
  if (progress) {
    hooks.on_iteration = [K = spec.solver.iterations](const IterationRecord& r) {
      char step[32] = "-";
      if (r.step) std::snprintf(step, sizeof step, "%g", *r.step);
      std::fprintf(stderr, "k %4d/%d  J %.10g  Theta %.6g  step %s\n", r.k, K, r.J, r.theta, step);
    };
    hooks.on_start = [M = spec.solver.starts.size()](int i, const StartOutcome& s) {
      std::fprintf(stderr, "start %d/%zu  %s  J %.10g  Theta %.6g  gradient %.3g  k %d\n", i + 1, M,
                   name(s.status), s.J, s.theta, s.gradient_norm, s.iterations);
    };
    hooks.on_restart = [](const Restart& r) {
      std::fprintf(stderr, "restart in %s coordinates: %s\n", name(r.coordinates),
                   r.reason.c_str());
    };
  }
  const SolveResult result = solve(spec, hooks);
  if (progress && !result.sensitivities.empty()) print_sensitivities(result);
  json j = codec::to_json(result, codec::provenance(spec));
  j["spec"] = codec::to_json(spec);
  out.print(j);
  // The result's warnings also go to standard error, where a terminal user
  // sees them (the breakdown's own line follows below).
  for (const std::string& w : result.warnings)
    if (result.status != SolveStatus::breakdown || w != "numerical breakdown: " + result.breakdown)
      std::fprintf(stderr, "otoc: warning: %s\n", w.c_str());
  if (result.status == SolveStatus::breakdown) {
    std::fprintf(stderr, "otoc: numerical breakdown: %s\n", result.breakdown.c_str());
    return 1;
  }
  return 0;
}

int cmd_simulate(const Args& args) {
  if (wants_help(args, R"(usage: otoc simulate FILE|- [--pretty]

Simulates the model in FILE (a JSON simulation spec: {"model": "game"|"opinion",
"game", "initial", "horizon", "dt", optional "control"}, or a simulate preset
with overrides) and prints the trajectory on the grid t_i = i*dt with the
game's regime.
)"))
    return 0;
  Output out;
  const SimulationSpec spec = codec::parse_simulation(read_json(file_argument(args, out)));
  json j = codec::to_json(simulate(spec), codec::provenance(spec));
  j["spec"] = codec::to_json(spec);
  out.print(j);
  return 0;
}

int cmd_regime(const Args& args) {
  if (wants_help(args, R"(usage: otoc regime FILE|-
       otoc regime --A0 R,S,T,P [--A1 R,S,T,P] [--theta X] [--epsilon X]

Classifies a game into the regimes of the paper's Figure 1 (TOC1-4, V1, V2,
OTOC, or boundary) and lists the fixed points of the uncontrolled dynamics with
the eigenvalues of their Jacobians. FILE holds {"game": {...}}, any problem or
simulation spec, or {"preset": NAME}. Defaults: A1 = 3,1,6,2, theta = 0.5, epsilon = 1.
)"))
    return 0;
  Game game;
  bool have_flags = false, have_A0 = false;
  std::string file;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&]() -> const std::string& {
      if (i + 1 >= args.size()) throw UsageError(a + " needs a value");
      have_flags = true;
      return args[++i];
    };
    if (a == "--A0")
      game.A0 = parse_payoffs(a, value()), have_A0 = true;
    else if (a == "--A1")
      game.A1 = parse_payoffs(a, value());
    else if (a == "--theta")
      game.theta = parse_number(a, value());
    else if (a == "--epsilon")
      game.epsilon = parse_number(a, value());
    else if (a.size() > 1 && a[0] == '-')
      throw UsageError("unknown option '" + a + "'");
    else
      file = a;
  }
  if (have_flags && !file.empty()) throw UsageError("give either FILE or --A0 ..., not both");
  if (have_flags) {
    if (!have_A0) throw UsageError("--A0 R,S,T,P is required");
    if (auto errors = validate(game); !errors.empty()) throw InvalidSpec(std::move(errors));
  } else if (!file.empty()) {
    game = codec::parse_regime(read_json(file));
  } else {
    throw UsageError("missing FILE or --A0 R,S,T,P");
  }
  std::cout << codec::regime_result(game).dump(2) << "\n";
  return 0;
}

int cmd_presets(const Args& args) {
  if (wants_help(args, "usage: otoc presets [--json]\n\nLists the paper's presets.\n")) return 0;
  const bool as_json = !args.empty() && args[0] == "--json";
  if (!args.empty() && !as_json) throw UsageError("unknown option '" + args[0] + "'");
  json list = json::array();
  for (const auto& p : presets()) {
    if (as_json) {
      list.push_back({{"name", p.name}, {"kind", p.kind}, {"description", p.description}});
    } else {
      std::printf("%-10s %-9s %s\n", p.name.c_str(), p.kind.c_str(), p.description.c_str());
    }
  }
  if (as_json) std::cout << list.dump(2) << "\n";
  return 0;
}

int cmd_preset(const Args& args) {
  if (wants_help(args, R"(usage: otoc preset NAME

Prints the spec of one preset (see otoc presets), ready for otoc solve or
otoc simulate:  otoc preset fig4a | otoc solve -
)"))
    return 0;
  if (args.size() != 1) throw UsageError("usage: otoc preset NAME");
  const Preset* p = find_preset(args[0]);
  if (!p) throw UsageError("no preset named '" + args[0] + "' (see otoc presets)");
  std::cout << p->spec.dump(2) << "\n";
  return 0;
}

}  // namespace otoc::cli
