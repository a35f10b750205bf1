// Method lbfgsb (L-BFGS-B on the exact gradient), gradient_norm, multi-start
// and cancel between the passes of an iteration.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <set>

#include "exact_gradient.hpp"
#include "helpers.hpp"
#include "lbfgsb.hpp"
#include "problems.hpp"

using namespace otoc;
using otoc::test::preset_spec;

namespace {

const std::string kSmooth[] = {"fig4a", "fig4b", "fig5a", "fig5b"};

ProblemSpec lbfgsb_spec(const std::string& name, int iterations) {
  ProblemSpec spec = preset_spec(name);
  spec.solver.method = SolverMethod::lbfgsb;
  spec.solver.iterations = iterations;
  spec.after_horizon = 0;
  return spec;
}

}  // namespace

TEST_CASE("lbfgsb: J never decreases and every control stays in the control set") {
  for (const std::string name : {"fig2a", "fig4a", "fig4b", "fig5a", "fig5b"}) {
    CAPTURE(name);
    const ProblemSpec spec = lbfgsb_spec(name, 25);
    const SolveResult r = solve(spec);
    REQUIRE(r.has_solution());
    REQUIRE(r.history.size() >= 2);
    for (std::size_t k = 1; k < r.history.size(); ++k) {
      CAPTURE(k);
      CHECK(r.history[k].J > r.history[k - 1].J);
      CHECK(r.history[k].theta <= 0);
      CHECK(r.history[k - 1].step);
    }
    CHECK(!r.history.back().step);
    CHECK(r.J == r.history.back().J);
    const detail::ControlBounds b = detail::control_bounds(spec.problem, spec.u_max);
    CHECK(std::all_of(r.u.begin(), r.u.end(), [&](double u) { return u >= b.lo && u <= b.hi; }));
    CHECK(test::all_finite(r.u));
    CHECK(std::isfinite(r.gradient_norm));
    // Each evaluation is a forward pass; each accepted one (at least every
    // iterate) has a reverse sweep giving its exact gradient and its costate.
    CHECK(r.stats.gradient_passes <= r.stats.forward_passes);
    CHECK(r.stats.backward_passes == r.stats.gradient_passes);
    CHECK(r.stats.backward_passes >= static_cast<long>(r.history.size()));
    // An independent evaluation of the returned control gives the returned J, bit for bit.
    ProblemSpec again = spec;
    again.solver.method = SolverMethod::hill_climb;
    again.solver.iterations = 0;
    again.solver.initial_guess = {GuessKind::values, 0, r.u, std::nullopt, {}, std::nullopt};
    CHECK(solve(again).J == r.J);
  }
  // The incentive's bounds are active: a bang-bang-like control touches +-u_max.
  const SolveResult inc = solve(lbfgsb_spec("fig2a", 25));
  CHECK(std::count(inc.u.begin(), inc.u.end(), 1.0) + std::count(inc.u.begin(), inc.u.end(), -1.0) >
        100);
}

TEST_CASE("lbfgsb converges above Algorithm 1's plateau on the smooth presets") {
  // SPEC section 7: L-BFGS-B from u_0 = 0 converges to 8.6331962, 22.2311577
  // and 6.8936652; Algorithm 1 plateaus at 8.6331951, 22.2311291 and
  // 6.8936605 after 1,300-4,600 passes.
  struct Target {
    const char* name;
    double J;
    Coordinates coordinates;
  };
  // fig5b passes within 4e-12 of x = 1, where the plain pass's J is rounding
  // noise at the 1e-5 to 1e-4 level (test_rounding.cpp): there the line
  // search climbs the noise and stalls in it, wherever its path happens to
  // meet it. In logit coordinates J keeps its digits and lbfgsb converges to
  // the accurately computed optimum, 10.2474735.
  for (const Target t : {Target{"fig4a", 8.6331962, Coordinates::plain},
                         Target{"fig4b", 22.2311577, Coordinates::plain},
                         Target{"fig5a", 6.8936652, Coordinates::plain},
                         Target{"fig5b", 10.2474735, Coordinates::logit}}) {
    CAPTURE(t.name);
    ProblemSpec spec = lbfgsb_spec(t.name, 3000);
    spec.solver.coordinates = t.coordinates;
    const SolveResult r = solve(spec);
    CHECK(std::abs(r.J - t.J) < 5e-8);          // the value to its seventh decimal
    CHECK(r.status == SolveStatus::tolerance);  // stopped by a test, not the budget
    CHECK(r.convergence == Convergence::converged);
    CHECK(r.gradient_norm <= 1e-4);
  }
}

TEST_CASE("lbfgsb reaches hill_climb's published-iteration J in at most half its passes") {
  for (const std::string& name : kSmooth) {
    CAPTURE(name);
    // fig5b in logit coordinates: in plain ones both methods' J near x = 1
    // is rounding noise (test_rounding.cpp), and reaching one noisy value
    // with the other method says nothing.
    ProblemSpec hill_spec = preset_spec(name);
    if (name == "fig5b") hill_spec.solver.coordinates = Coordinates::logit;
    const SolveResult hill = solve(hill_spec);
    // The smallest evaluation budget whose run reaches hill_climb's J: its
    // stats count every pass (failed line searches and retries included).
    ProblemSpec spec = lbfgsb_spec(name, 3000);
    spec.solver.coordinates = hill_spec.solver.coordinates;
    auto reaches = [&](int budget) {
      spec.solver.lbfgsb.max_evaluations = budget;
      return solve(spec).J >= hill.J;
    };
    int lo = 1, hi = 1;
    while (!reaches(hi)) lo = hi + 1, hi *= 2;
    while (lo < hi) {
      const int mid = (lo + hi) / 2;
      if (reaches(mid))
        hi = mid;
      else
        lo = mid + 1;
    }
    spec.solver.lbfgsb.max_evaluations = hi;
    const SolveResult lb = solve(spec);
    CAPTURE(hill.stats.passes());
    CAPTURE(lb.stats.passes());
    REQUIRE(lb.J >= hill.J);
    CHECK(2 * lb.stats.passes() <= hill.stats.passes());
    // The counts measured with the Cauchy point scaled to unit norm while
    // the memory is empty and the search growing along the projected path
    // where J curves upwards (docs/solvers.md; fig4b's was 87 without the
    // growth, fig5a's 269): deterministic, so any change of path shows here.
    const std::map<std::string, long> measured = {
        {"fig4a", 31}, {"fig4b", 98}, {"fig5a", 216}, {"fig5b", 83}};
    CHECK(lb.stats.passes() <= measured.at(name));
  }
}

TEST_CASE("lbfgsb stops on its evaluation budget with status iterations") {
  ProblemSpec spec = lbfgsb_spec("fig4a", 1000);
  spec.solver.lbfgsb.max_evaluations = 7;
  const SolveResult r = solve(spec);
  CHECK(r.status == SolveStatus::iterations);
  CHECK(r.stats.forward_passes == 7);
  CHECK(r.J == r.history.back().J);
}

TEST_CASE("gradient_norm: Theta = 0 does not make a control optimal (fig2b run on)") {
  // SPEC section 7: fig2b run on until Theta = 0 exactly (u = u* on every
  // interval) is still improved by the exact gradient.
  ProblemSpec spec = preset_spec("fig2b");
  spec.solver.iterations = 200;
  const SolveResult r = solve(spec);
  CHECK(r.theta == 0);
  CHECK(r.status == SolveStatus::tolerance);
  CHECK(r.gradient_norm > 1e-3);
  // And it is the projected exact gradient: for the bang-bang control every
  // component pushing past +-u_max is ignored, the others count.
  const Grid grid = validated_grid(spec);
  const std::vector<double> g(r.u.size(), 0.5 * grid.dt);
  const detail::ControlBounds b{-1, 1};
  std::vector<double> at_top(r.u.size(), 1.0);
  CHECK(detail::projected_gradient_norm(at_top, g, b, grid.dt) == 0);
  at_top[3] = 0.25;
  CHECK(detail::projected_gradient_norm(at_top, g, b, grid.dt) == 0.5);
}

TEST_CASE("multi-start: the same answer with 1 and 2 threads, ties to the lowest index") {
  ProblemSpec spec = preset_spec("fig4a");
  spec.horizon = 10;
  spec.after_horizon = 0;
  spec.solver.iterations = 5;
  spec.solver.starts = {
      InitialGuess{GuessKind::constant, 0.3, {}, std::nullopt, {}, std::nullopt}, InitialGuess{},
      InitialGuess{GuessKind::constant, -0.5, {}, std::nullopt, {}, std::nullopt}, InitialGuess{}};
  spec.solver.threads = 1;
  const SolveResult one = solve(spec);
  spec.solver.threads = 2;
  const SolveResult two = solve(spec);
  CHECK(one.J == two.J);
  CHECK(one.u == two.u);
  REQUIRE(one.starts.size() == 4);
  REQUIRE(two.starts.size() == 4);
  for (std::size_t i = 0; i < 4; ++i) {
    CHECK(one.starts[i].J == two.starts[i].J);
    CHECK(one.starts[i].iterations == two.starts[i].iterations);
  }
  // Each start is the single solve of its guess.
  ProblemSpec single = spec;
  single.solver.starts.clear();
  single.solver.initial_guess = spec.solver.starts[2];
  CHECK(solve(single).J == one.starts[2].J);
  // Starts 1 and 3 are the same guess: the winner, if either, is 1.
  double best = -1e300;
  for (const auto& s : one.starts) best = std::max(best, s.J);
  CHECK(one.J == best);
  CHECK(one.starts[1].J == one.starts[3].J);
  if (one.starts[1].J == best && one.starts[0].J < best)
    CHECK(one.warnings.back().find("start 1 of 4") != std::string::npos);
  CHECK(one.stats.forward_passes == [&] {
    long sum = 0;
    for (std::size_t i = 0; i < 4; ++i) {
      ProblemSpec s = single;
      s.solver.initial_guess = spec.solver.starts[i];
      sum += solve(s).stats.forward_passes;
    }
    return sum;
  }());
}

TEST_CASE("fig2-global: the fig2a problem from sign-feedback starts finds J >= 29.97") {
  ProblemSpec spec = preset_spec("fig2-global");
  REQUIRE(spec.solver.starts.size() >= 2);
  for (const auto& s : spec.solver.starts) {
    CHECK(s.kind == GuessKind::sign_feedback);
    REQUIRE(s.threshold);
    CHECK(*s.threshold >= 0.5);
    CHECK(*s.threshold <= 0.68);  // SPEC section 7: [0.5, 0.68] reach 29.97
  }
  std::set<int> finished;
  SolveHooks hooks;
  hooks.on_start = [&](int i, const StartOutcome& o) {
    CHECK(o.solved);
    finished.insert(i);
  };
  const SolveResult r = solve(spec, hooks);
  CHECK(r.J >= 29.97);
  CHECK(finished.size() == spec.solver.starts.size());
  // fig2a's own start, u_0 = 0, stops at 25.635 (SPEC section 7).
  CHECK(solve(preset_spec("fig2a")).J < 25.64);
  // A threshold other than 1/(1+theta) is a different start.
  CHECK(r.starts[0].J != r.starts[1].J);
}

TEST_CASE("multi-start: cancel stops every start, keeping what finished") {
  ProblemSpec spec = preset_spec("fig4a");
  spec.horizon = 10;
  spec.after_horizon = 0;
  spec.solver.iterations = 5;
  spec.solver.starts = {InitialGuess{}, InitialGuess{}, InitialGuess{}};
  spec.solver.threads = 1;
  int polls = 0;
  SolveHooks hooks;
  hooks.cancel_requested = [&] { return ++polls > 8; };  // during the second start
  const SolveResult r = solve(spec, hooks);
  CHECK(r.status == SolveStatus::cancelled);
  REQUIRE(r.has_solution());
  REQUIRE(r.starts.size() == 3);
  CHECK(r.starts[0].solved);
  CHECK(r.starts[2].status == SolveStatus::cancelled);
  CHECK(!r.starts[2].solved);
}

TEST_CASE("cancel is polled between the line-search passes of one iteration") {
  for (SolverMethod method : {SolverMethod::hill_climb, SolverMethod::lbfgsb}) {
    CAPTURE(name(method));
    // fig2a's Armijo searches need several batches of trials, and lbfgsb's
    // More-Thuente searches several evaluations.
    ProblemSpec spec = preset_spec(method == SolverMethod::lbfgsb ? "fig4b" : "fig2a");
    spec.solver.method = method;
    spec.solver.iterations = 10;
    spec.after_horizon = 0;
    int polls = 0;
    SolveHooks hooks;
    hooks.cancel_requested = [&] { return ++polls, false; };
    const SolveResult full = solve(spec, hooks);
    const int iterates = static_cast<int>(full.history.size());
    CHECK(polls > iterates);  // more polls than the one before each iteration
    // Cancelling at any poll returns an iterate of the full run, J and all.
    for (int stop_at : {2, polls / 2, polls - 1}) {
      CAPTURE(stop_at);
      int n = 0;
      hooks.cancel_requested = [&] { return ++n >= stop_at; };
      const SolveResult c = solve(spec, hooks);
      CHECK(c.status == SolveStatus::cancelled);
      REQUIRE(c.has_solution());
      const std::size_t k = c.history.size() - 1;
      REQUIRE(k < full.history.size());
      CHECK(c.J == full.history[k].J);
      CHECK(c.theta == full.history[k].theta);
      CHECK(!c.history.back().step);
    }
  }
}

TEST_CASE("cancel inside a pass of a fine grid ends with the last complete iterate") {
  // 50,000 intervals: every forward, trial batch and backward pass polls
  // three times inside (every 2^14 intervals). Cancelling at each poll in
  // turn must give back a prefix of the uninterrupted climb: the control,
  // history, trajectory and costate of a solve stopped by its iteration
  // budget at the same iterate, bit for bit, never a partial pass's numbers.
  for (SolverMethod method : {SolverMethod::hill_climb, SolverMethod::lbfgsb}) {
    const std::string method_name = name(method);
    CAPTURE(method_name);
    ProblemSpec spec = preset_spec("fig2a");
    spec.solver.method = method;
    spec.solver.dt = 0.002;
    spec.solver.iterations = 3;
    spec.after_horizon = 0;
    std::vector<SolveResult> budget;  // budget[k]: stopped by iterations = k
    for (int k = 0; k <= 3; ++k) {
      ProblemSpec s = spec;
      s.solver.iterations = k;
      budget.push_back(solve(s));
      REQUIRE(budget.back().history.size() == static_cast<std::size_t>(k + 1));
    }
    // Polls per iterate: the uninterrupted run's, with the iterate each one came after.
    std::vector<int> reported_before;  // reported_before[p]: iterates reported before poll p
    int reported = 0;
    SolveHooks count;
    count.on_iteration = [&](const IterationRecord&) { ++reported; };
    count.cancel_requested = [&] { return reported_before.push_back(reported), false; };
    solve(spec, count);
    const int polls = static_cast<int>(reported_before.size());
    // Between passes there are at most 6 polls (one before each iteration,
    // one before each of lbfgsb's evaluations after the first): most of
    // these are inside passes.
    CHECK(polls > 12);
    int without_iterate = 0, at_previous = 0;
    for (int stop_at = 1; stop_at <= polls; ++stop_at) {
      CAPTURE(stop_at);
      int n = 0;
      SolveHooks hooks;
      hooks.cancel_requested = [&] { return ++n >= stop_at; };
      const SolveResult c = solve(spec, hooks);
      CHECK(c.status == SolveStatus::cancelled);
      if (!c.has_solution()) {
        ++without_iterate;  // inside u_0's own passes
        CHECK(reported_before[stop_at - 1] == 0);
        continue;
      }
      const std::size_t k = c.history.size() - 1;
      REQUIRE(k <= 3);
      // Iterate k is reported as its line search ends. A cancel in the line
      // search of the next keeps that one (k + 1 iterates before the poll,
      // k + 2 kept); inside its backward pass it keeps u_k (k + 1 and k + 1).
      const int before = reported_before[stop_at - 1];
      CHECK((static_cast<int>(c.history.size()) == before ||
             static_cast<int>(c.history.size()) == before + 1));
      if (static_cast<int>(c.history.size()) == before) ++at_previous;
      const SolveResult& b = budget[k];
      CHECK(c.u == b.u);
      CHECK(c.J == b.J);
      CHECK(c.theta == b.theta);
      CHECK(c.gradient_norm == b.gradient_norm);
      CHECK(!c.history.back().step);
      for (std::size_t j = 0; j <= k; ++j) CHECK(c.history[j].J == b.history[j].J);
      CHECK(c.trajectory.x == b.trajectory.x);
      CHECK(c.lambda_x == b.lambda_x);
      CHECK(c.lambda_n == b.lambda_n);
    }
    if (method == SolverMethod::hill_climb) {
      CHECK(without_iterate > 0);  // u_0's forward and backward passes poll too
      CHECK(at_previous > 0);      // and so does every later backward pass
    }
  }
}

TEST_CASE("lbfgsb's subspace step: in the box, downhill, the model's minimiser where it can be") {
  // Random compact L-BFGS models of strongly coupled quadratics (a rank-one
  // term over a small diagonal) on a box with many variables near a bound.
  // The Cauchy point is LBFGSpp's; the subspace step is the model's
  // minimiser over the variables free there (so the model's gradient
  // vanishes on them), projected onto the box, or, where the projection
  // turns it uphill (a coupled variable clipped hard at its bound), the
  // segment from the Cauchy point towards it, truncated at the box.
  using Vector = Eigen::VectorXd;
  constexpr int n = 8, m = 5;
  std::mt19937 rng(20);
  std::uniform_real_distribution<double> uniform(0, 1);
  std::normal_distribution<double> normal(0, 1);
  int projected_minimisers = 0, truncated_steps = 0, interior = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    Vector v(n), D(n);
    for (int i = 0; i < n; ++i) v[i] = normal(rng), D[i] = 1e-3 + 0.02 * uniform(rng);
    const Eigen::MatrixXd A =
        std::pow(10.0, 2 * uniform(rng)) * (Eigen::MatrixXd(D.asDiagonal()) + v * v.transpose());
    LBFGSpp::BFGSMat<double, true> bfgs;
    bfgs.reset(n, m);
    for (int k = 0; k < m; ++k) {
      Vector s(n);
      for (int i = 0; i < n; ++i) s[i] = normal(rng);
      bfgs.add_correction(s, A * s);
    }
    const Vector lb = Vector::Zero(n), ub = Vector::Ones(n);
    Vector x(n), g(n);
    for (int i = 0; i < n; ++i) {
      x[i] = uniform(rng) < 0.5 ? 0.2 * uniform(rng) : uniform(rng);
      g[i] = normal(rng);
    }
    Vector xcp, vecc, d;
    std::vector<int> newact, free;
    LBFGSpp::Cauchy<double>::get_cauchy_point(bfgs, x, g, lb, ub, xcp, vecc, newact, free);
    bool truncated = false;
    detail::lbfgsb_detail::subspace_step(bfgs, x, xcp, g, lb, ub, vecc, newact, free, d,
                                         &truncated);
    CAPTURE(trial);
    // In the box, to the last bit.
    for (int i = 0; i < n; ++i) {
      CHECK(x[i] + d[i] >= lb[i]);
      CHECK(x[i] + d[i] <= ub[i]);
    }
    // The model m(s) = g's + s'Bs / 2, B the compact matrix theta I - W M W'.
    auto B_times = [&](const Vector& s) {
      Vector Ws, MWs;
      bfgs.apply_Wtv(s, Ws);
      bfgs.apply_Mv(Ws, MWs);
      Vector Bs = bfgs.theta() * s;
      for (int i = 0; i < n; ++i) Bs[i] -= bfgs.Wb(i).dot(MWs);
      return Bs;
    };
    auto model = [&](const Vector& s) { return g.dot(s) + 0.5 * s.dot(B_times(s)); };
    const Vector to_cauchy = xcp - x;
    if (to_cauchy.squaredNorm() == 0) continue;  // x is stationary in the box
    CHECK(g.dot(d) < 0);
    if (truncated) {
      ++truncated_steps;
      // From the Cauchy point towards the minimiser: the model only falls.
      CHECK(model(d) <= model(to_cauchy) + 1e-12 * std::abs(model(to_cauchy)));
    } else {
      ++projected_minimisers;
      bool inside = true;
      for (int i : free) inside = inside && x[i] + d[i] > lb[i] && x[i] + d[i] < ub[i];
      if (inside) {
        ++interior;
        // Unprojected: the model's gradient g + B d vanishes on the free variables.
        const Vector grad = g + B_times(d);
        for (int i : free) CHECK(std::abs(grad[i]) <= 1e-8 * g.lpNorm<Eigen::Infinity>());
      }
    }
  }
  CAPTURE(projected_minimisers);
  CAPTURE(interior);
  CAPTURE(truncated_steps);
  CHECK(interior > 20);         // the minimiser itself was checked
  CHECK(truncated_steps > 20);  // and so was the truncated segment
  CHECK(projected_minimisers - interior > 20);
}
