// otoc reproduce and otoc bench: the paper's presets against its numbers.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>

#include "commands.hpp"
#include "otoc/codec/codec.hpp"
#include "otoc/codec/presets.hpp"
#include "otoc/evaluate.hpp"
#include "otoc/solver.hpp"

namespace otoc::cli {
namespace {

using Clock = std::chrono::steady_clock;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// The paper's six (a solve preset with a published J).
std::vector<const Preset*> solve_presets() {
  std::vector<const Preset*> out;
  for (const auto& p : presets())
    if (p.kind == "solve" && p.published_J) out.push_back(&p);
  return out;
}

int parse_runs(const Args& args, int fallback) {
  int runs = fallback;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--runs" && i + 1 < args.size()) {
      try {
        runs = std::stoi(args[++i]);
      } catch (const std::exception&) {
        throw UsageError("--runs needs a whole number");
      }
      if (runs < 1 || runs > 1000) throw UsageError("--runs must be in [1, 1000]");
    } else {
      throw UsageError("unknown option '" + args[i] + "'");
    }
  }
  return runs;
}

}  // namespace

int cmd_reproduce(const Args& args) {
  if (wants_help(args, R"(usage: otoc reproduce

Solves the six presets of the paper (SPEC section 6) and prints J and Theta
beside the published values and those of an independent implementation of the
same discretisation. Exits 1 if any J is more than 0.5% from the published one.
)"))
    return 0;
  if (!args.empty()) throw UsageError("unknown option '" + args[0] + "'");
  std::printf("%-6s %-10s %12s %10s %8s %12s %11s %11s %5s %9s %9s\n", "preset", "problem", "J",
              "published", "diff", "independent", "Theta", "published", "iter", "ms", "paper s");
  bool all_close = true;
  double total_ms = 0, total_paper = 0;
  for (const Preset* p : solve_presets()) {
    const ProblemSpec spec = codec::parse_problem(p->spec);
    const SolveResult r = solve(spec);
    const double diff = (r.J - *p->published_J) / *p->published_J;
    all_close = all_close && std::abs(diff) <= 0.005;
    total_ms += r.stats.solve_ms;
    total_paper += *p->paper_seconds;
    std::printf("%-6s %-10s %12.6f %10.6g %+7.3f%% %12.6g %11.3e %11.3e %5zu %9.1f %9.1f\n",
                p->name.c_str(), name(spec.problem), r.J, *p->published_J, 100 * diff,
                *p->independent_J, r.theta, *p->published_theta, r.history.size() - 1,
                r.stats.solve_ms, *p->paper_seconds);
  }
  std::printf("\nall six: %.0f ms here against %.0f s of MATLAB in the paper (%.0fx)\n", total_ms,
              total_paper, 1000 * total_paper / total_ms);
  std::printf("%s\n", all_close ? "every J is within 0.5% of the published value"
                                : "SOME J IS MORE THAN 0.5% FROM THE PUBLISHED VALUE");
  return all_close ? 0 : 1;
}

int cmd_bench(const Args& args) {
  if (wants_help(args, R"(usage: otoc bench [--runs N]

Solves the six presets of the paper N times each (default 9) on one thread and
prints per preset J, Theta, iterations, forward/backward passes and the median
wall time, then the median time of all six together and of one forward pass of
fig4a (5,000 intervals, 10,000 RK4 steps), against the targets of 0.5 s and
0.6 ms.
)"))
    return 0;
  const int runs = parse_runs(args, 9);
  std::printf("%-6s %12s %11s %10s %5s %5s %5s %9s %9s\n", "preset", "J", "Theta", "published",
              "iter", "fwd", "bwd", "median ms", "min ms");
  std::vector<double> totals(runs, 0.0);
  for (const Preset* p : solve_presets()) {
    const ProblemSpec spec = codec::parse_problem(p->spec);
    std::vector<double> ms;
    SolveResult r;
    for (int i = 0; i < runs; ++i) {
      const auto t0 = Clock::now();
      r = solve(spec);
      ms.push_back(ms_since(t0));
      totals[i] += ms.back();
    }
    std::printf("%-6s %12.6f %11.3e %10.6g %5zu %5ld %5ld %9.2f %9.2f\n", p->name.c_str(), r.J,
                r.theta, *p->published_J, r.history.size() - 1, r.stats.forward_passes,
                r.stats.backward_passes, median(ms), *std::min_element(ms.begin(), ms.end()));
  }

  ControlEvaluator fig4a(codec::parse_problem(find_preset("fig4a")->spec));
  const std::vector<double> u(fig4a.intervals(), 0.0);
  std::vector<double> pass_ms;
  for (int i = 0; i < 50 * runs; ++i) {
    const auto t0 = Clock::now();
    if (!fig4a.objective(u)) throw std::runtime_error("fig4a forward pass failed");
    pass_ms.push_back(ms_since(t0));
  }
  const double total = median(totals), pass = median(pass_ms);
  std::printf("\nall six presets: median %.1f ms over %d runs (target 500 ms: %s)\n", total, runs,
              total <= 500 ? "met" : "MISSED");
  std::printf("fig4a forward pass: median %.3f ms over %zu passes (target 0.6 ms: %s)\n", pass,
              pass_ms.size(), pass <= 0.6 ? "met" : "MISSED");
  return 0;
}

}  // namespace otoc::cli
