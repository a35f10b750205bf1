// otoc reproduce and otoc bench: the paper's presets against its numbers.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <optional>
#include <string>
#include <thread>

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

struct BenchOptions {
  int runs = 9;
  bool bound_heavy_only = false;
  bool sensitivities_only = false;
  std::string bound_heavy_data = OTOC_BOUND_HEAVY_JSON;
};

BenchOptions parse_bench_options(const Args& args) {
  BenchOptions o;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--runs" && i + 1 < args.size()) {
      try {
        o.runs = std::stoi(args[++i]);
      } catch (const std::exception&) {
        throw UsageError("--runs needs a whole number");
      }
      if (o.runs < 1 || o.runs > 1000) throw UsageError("--runs must be in [1, 1000]");
    } else if (args[i] == "--only" && i + 1 < args.size()) {
      const std::string only = args[++i];
      if (only != "bound-heavy" && only != "sensitivities")
        throw UsageError("--only takes 'bound-heavy' or 'sensitivities'");
      o.bound_heavy_only = only == "bound-heavy";
      o.sensitivities_only = only == "sensitivities";
    } else if (args[i] == "--bound-heavy-data" && i + 1 < args.size()) {
      o.bound_heavy_data = args[++i];
    } else {
      throw UsageError("unknown option '" + args[i] + "'");
    }
  }
  return o;
}

// Evaluations (lbfgsb: a forward pass with its gradient) until the first
// iterate with J >= target: one for u_0 and backtracks + 1 per iteration.
std::optional<int> evaluations_to(const SolveResult& r, double target, int& iterate) {
  int evaluations = 1;
  for (const IterationRecord& rec : r.history) {
    if (rec.J >= target) {
      iterate = rec.k;
      return evaluations;
    }
    evaluations += rec.backtracks + 1;
  }
  return std::nullopt;
}

// hill_climb against lbfgsb on the four smooth presets, side by side in one
// run: Algorithm 1's passes and time for the published iterations, and
// lbfgsb's to the first iterate reaching that J (its evaluation budget cut
// there); then lbfgsb run to convergence, and fig2-global.
void compare_methods(int runs) {
  std::printf(
      "\nhill_climb (published iterations) against lbfgsb to the same J, medians of %d runs\n",
      runs);
  std::printf("%-6s %12s %7s %9s %12s %7s %9s %7s %7s %12s %7s %9s\n", "preset", "hill J", "passes",
              "ms", "lbfgsb J", "passes", "ms", "passes", "time", "converged J", "passes", "ms");
  double hill_total = 0, lb_total = 0;
  for (const char* name : {"fig4a", "fig4b", "fig5a", "fig5b"}) {
    ProblemSpec hill_spec = codec::parse_problem(find_preset(name)->spec);
    // fig5b's plain J near x = 1 is rounding noise at the 1e-5 to 1e-4 level
    // (README, "J's digits near the corners"): both methods run in logit
    // coordinates, where it has its digits.
    if (std::string(name) == "fig5b") hill_spec.solver.coordinates = Coordinates::logit;
    ProblemSpec lb_spec = hill_spec;
    lb_spec.solver.method = SolverMethod::lbfgsb;
    lb_spec.solver.iterations = 100000;
    const SolveResult converged = solve(lb_spec);
    // The evaluation budget that ends lbfgsb at its first iterate reaching
    // hill_climb's J (a taken best trial adds a forward pass to the budget).
    const SolveResult hill_once = solve(hill_spec);
    int iterate = 0;
    ProblemSpec cut = lb_spec;
    if (const auto evaluations = evaluations_to(converged, hill_once.J, iterate)) {
      cut.solver.lbfgsb.max_evaluations = *evaluations;
      while (solve(cut).J < hill_once.J && cut.solver.lbfgsb.max_evaluations < 100000)
        ++cut.solver.lbfgsb.max_evaluations;
    }
    std::vector<double> hill_ms, lb_ms;
    SolveResult hill, lb;
    for (int i = 0; i < runs; ++i) {
      hill = solve(hill_spec);
      hill_ms.push_back(hill.stats.solve_ms);
      lb = solve(cut);
      lb_ms.push_back(lb.stats.solve_ms);
    }
    const double h = median(hill_ms), l = median(lb_ms);
    hill_total += h, lb_total += l;
    std::printf("%-6s %12.7f %7ld %9.1f %12.7f %7ld %9.1f %6.2fx %6.2fx %12.7f %7ld %9.1f\n", name,
                hill.J, hill.stats.passes(), h, lb.J, lb.stats.passes(), l,
                static_cast<double>(lb.stats.passes()) / static_cast<double>(hill.stats.passes()),
                l / h, converged.J, converged.stats.passes(), converged.stats.solve_ms);
  }
  std::printf("four together: hill_climb %.1f ms, lbfgsb %.1f ms (%.2fx; target 0.7x)\n",
              hill_total, lb_total, lb_total / hill_total);
  std::printf("(fig5b in logit coordinates, where its J keeps its digits)\n");

  const Preset& global = *find_preset("fig2-global");
  const ProblemSpec spec = codec::parse_problem(global.spec);
  std::vector<double> ms;
  SolveResult r;
  for (int i = 0; i < runs; ++i) {
    r = solve(spec);
    ms.push_back(r.stats.solve_ms);
  }
  std::printf(
      "fig2-global: J %.7f from %zu starts on %u hardware threads, %ld passes, median %.1f "
      "ms (target J >= 29.97 in 1 s: %s)\n",
      r.J, spec.solver.starts.size(), std::max(1u, std::thread::hardware_concurrency()),
      r.stats.passes(), median(ms), r.J >= 29.97 && median(ms) <= 1000 ? "met" : "MISSED");
}

// One exact-gradient sweep as lbfgsb runs it (after a forward pass keeping
// its RK4 stages) against one plain forward pass, per problem type, on the
// given control (u_0 of each preset): medians over `repeats` of each.
void gradient_sweeps(int repeats) {
  std::printf("\nexact gradient sweep against one forward pass, medians of %d each\n", repeats);
  std::printf("%-6s %-10s %9s %9s %9s %7s %9s %7s %7s\n", "preset", "problem", "fwd ms",
              "staged ms", "sweep ms", "sweep", "+costate", "both", "target");
  for (const char* name : {"fig2a", "fig4a", "fig5a"}) {
    const ProblemSpec spec = codec::parse_problem(find_preset(name)->spec);
    ControlEvaluator ev(spec);
    const std::vector<double> u = ev.initial_guess();
    std::vector<double> grad(u.size());
    std::vector<double> forward_ms, staged_ms, sweep_ms, costate_ms;
    for (int i = 0; i < repeats; ++i) {
      auto t0 = Clock::now();
      if (!ev.objective(u)) throw std::runtime_error(std::string(name) + ": forward pass failed");
      forward_ms.push_back(ms_since(t0));
      t0 = Clock::now();
      if (!ev.objective_keeping_stages(u)) throw std::runtime_error("forward pass failed");
      staged_ms.push_back(ms_since(t0));
      t0 = Clock::now();
      ev.exact_gradient(grad, false);
      sweep_ms.push_back(ms_since(t0));
      t0 = Clock::now();
      ev.exact_gradient(grad, true);
      costate_ms.push_back(ms_since(t0));
    }
    const double fwd = median(forward_ms), sweep = median(sweep_ms), both = median(costate_ms);
    std::printf("%-6s %-10s %9.3f %9.3f %9.3f %6.2fx %9.3f %6.2fx %7s\n", name,
                otoc::name(spec.problem), fwd, median(staged_ms), sweep, sweep / fwd, both,
                both / fwd, both / fwd <= 1.5 ? "met" : "MISSED");
  }
  std::printf(
      "(sweep: the gradient alone; +costate: with the RK4 costate for Theta in the same\n"
      " sweep, as lbfgsb runs it, against the target of 1.5x a forward pass)\n");
}

// The sensitivities' reverse sweep (every dJ/dp, one sweep along the
// returned control's pass, the stages recomputed) against one forward pass,
// on fig4a's converged lbfgsb control: medians over `repeats` of each.
void sensitivity_sweeps(int repeats) {
  std::printf("\nsensitivities' sweep against one forward pass, medians of %d each\n", repeats);
  std::printf("%-6s %-10s %9s %9s %7s %7s\n", "preset", "problem", "fwd ms", "sens ms", "ratio",
              "target");
  ProblemSpec spec = codec::parse_problem(find_preset("fig4a")->spec);
  spec.solver.method = SolverMethod::lbfgsb;
  spec.solver.iterations = 100000;
  const std::vector<double> u = solve(spec).u;
  ControlEvaluator ev(spec);
  std::vector<double> forward_ms, sens_ms;
  for (int i = 0; i < repeats; ++i) {
    auto t0 = Clock::now();
    const auto J = ev.objective(u);
    if (!J) throw std::runtime_error("fig4a: forward pass failed");
    forward_ms.push_back(ms_since(t0));
    t0 = Clock::now();
    if (ev.sensitivities(u, *J).empty()) throw std::runtime_error("fig4a: no sensitivities");
    sens_ms.push_back(ms_since(t0));
  }
  const double fwd = median(forward_ms), sens = median(sens_ms);
  std::printf("%-6s %-10s %9.3f %9.3f %6.2fx %7s\n", "fig4a", otoc::name(spec.problem), fwd, sens,
              sens / fwd, sens / fwd <= 1.5 ? "met" : "MISSED");
  std::printf("(target: at most 1.5x a forward pass)\n");
}

// The bound-heavy cases (tests/core/data/bound_heavy.json): lbfgsb from
// u_0 = 0 against the reference optimum of an independent method (SciPy's
// L-BFGS-B, m = 10, on an adjoint of its own; tests/core/reference/
// bound_heavy.py), its J and its evaluations, each one forward pass with its
// adjoint. The targets are the tests' (tests/core/test_bound_heavy.cpp):
// J within 1e-7 of the reference within 1.2 times its evaluations (the
// smallest budget of forward passes whose run gets there), and the run
// ending converged with gradient_norm at most 1e-4.
void bound_heavy(const std::string& path) {
  std::printf("\nbound-heavy cases: lbfgsb from u_0 = 0 against an independent L-BFGS-B (%s)\n",
              path.c_str());
  nlohmann::json data;
  try {
    data = read_json(path);
  } catch (const UsageError& e) {
    std::printf(
        "not run: %s (a source tree's tests/core/data/bound_heavy.json; "
        "--bound-heavy-data FILE names another)\n",
        e.what());
    return;
  }
  std::printf("%-22s %-5s %5s %15s %15s %9s %6s %6s %6s %6s %-13s %9s %8s\n", "case", "coord",
              "bound", "reference J", "otoc J", "rel.diff", "to1e-7", "ref", "ratio", "stop",
              "verdict", "grad.norm", "ms");
  int met = 0, cases = 0;
  for (const auto& c : data.at("cases")) {
    const ProblemSpec spec = codec::parse_problem(c.at("spec"));
    const SolveResult r = solve(spec);
    const double J_ref = c.at("J_ref").get<double>();
    const long nfev = c.at("nfev").get<long>();
    const double diff = (r.J - J_ref) / std::abs(J_ref);
    // The smallest evaluation budget whose run comes within 1e-7 of J_ref
    // (a budget ends the run at the iterate before the search it cuts).
    const double target = J_ref - 1e-7 * std::abs(J_ref);
    int iterate = 0;
    long to_target = -1;
    if (const auto evaluations = evaluations_to(r, target, iterate)) {
      ProblemSpec cut = spec;
      cut.solver.lbfgsb.max_evaluations = *evaluations;
      while (solve(cut).J < target && cut.solver.lbfgsb.max_evaluations < r.stats.forward_passes)
        ++cut.solver.lbfgsb.max_evaluations;
      to_target = cut.solver.lbfgsb.max_evaluations;
    }
    const double ratio = static_cast<double>(to_target) / static_cast<double>(nfev);
    const bool ok = to_target > 0 && std::abs(diff) <= 1e-7 && ratio <= 1.2 &&
                    r.convergence == Convergence::converged && r.gradient_norm <= 1e-4;
    met += ok ? 1 : 0, ++cases;
    std::printf(
        "%-22s %-5s %4.0f%% %15.10f %15.10f %+9.1e %6ld %6ld %5.2fx %6ld %-13s %9.1e %8.1f%s\n",
        c.at("name").get<std::string>().c_str(), name(r.coordinates),
        100 * c.at("on_bound").get<double>(), J_ref, r.J, diff, to_target, nfev, ratio,
        r.stats.forward_passes, name(r.convergence), r.gradient_norm, r.stats.solve_ms,
        ok ? "" : "  MISSED");
  }
  std::printf(
      "(bound: the share of the reference's optimal control on a bound; to1e-7: the forward\n"
      " passes lbfgsb needs to come within 1e-7 of the reference J; ref: the reference's\n"
      " evaluations, each a forward pass with its adjoint, to come as close and to pass its own\n"
      " stopping test; stop: lbfgsb's forward passes to its own stop, at f_tolerance 1e-13 or\n"
      " gradient_tolerance 1e-8. Targets: |rel.diff| <= 1e-7, ratio <= 1.2x, converged with\n"
      " gradient_norm <= 1e-4: met on %d of %d)\n",
      met, cases);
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
  if (wants_help(
          args,
          R"(usage: otoc bench [--runs N] [--only bound-heavy|sensitivities] [--bound-heavy-data FILE]

Solves the six presets of the paper N times each (default 9) on one thread and
prints per preset J, Theta, iterations, forward/backward passes and the median
wall time. Then, side by side in the same run, hill_climb against lbfgsb on the
four smooth presets (passes and median time of Algorithm 1's published
iterations, and of lbfgsb up to the first iterate reaching that J; lbfgsb's
converged J), and fig2-global (multi-start, all hardware threads); the
bound-heavy cases, lbfgsb from u_0 = 0 against the optimum and evaluation
count of an independent L-BFGS-B (tests/core/data/bound_heavy.json, or
FILE; --only bound-heavy runs this table alone); one
exact-gradient sweep against one forward pass per problem type (fig2a, fig4a,
fig5a at u_0; target 1.5x with the costate, as lbfgsb runs it); the
sensitivities' sweep against one forward pass on fig4a's lbfgsb optimum
(target 1.5x; --only sensitivities runs this table alone). Last the
median time of all six together and of one forward pass of fig4a (5,000
intervals, 10,000 RK4 steps), against the targets of 0.5 s and 0.6 ms.
)"))
    return 0;
  const BenchOptions options = parse_bench_options(args);
  if (options.bound_heavy_only) {
    bound_heavy(options.bound_heavy_data);
    return 0;
  }
  if (options.sensitivities_only) {
    sensitivity_sweeps(50 * options.runs);
    return 0;
  }
  const int runs = options.runs;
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

  compare_methods(runs);
  bound_heavy(options.bound_heavy_data);
  gradient_sweeps(50 * runs);
  sensitivity_sweeps(50 * runs);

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
