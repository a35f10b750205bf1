// Invariants of Algorithm 1, the adjoint gradient against finite differences,
// the Armijo line search, hooks and stop reasons.
#include <doctest/doctest.h>

#include <algorithm>

#include <cmath>
#include <limits>

#include "helpers.hpp"
#include "hill_climb.hpp"
#include "line_search.hpp"
#include "otoc/evaluate.hpp"

using namespace otoc;
using otoc::test::all_finite;
using otoc::test::preset_spec;

TEST_CASE("Theta <= 0 and J never decreases, on every preset") {
  for (const auto& name : test::solve_preset_names()) {
    CAPTURE(name);
    const SolveResult r = solve(preset_spec(name));
    REQUIRE(r.history.size() >= 2);
    for (std::size_t k = 0; k < r.history.size(); ++k) {
      CHECK(r.history[k].theta <= 0);
      CHECK(r.history[k].k == static_cast<int>(k));
      if (k > 0) CHECK(r.history[k].J >= r.history[k - 1].J);
      // Armijo's guarantee: the gain is at least alpha * step * |Theta|.
      if (r.history[k].step)
        CHECK(r.history[k + 1].J - r.history[k].J >=
              0.5 * *r.history[k].step * -r.history[k].theta);
    }
    CHECK(!r.history.back().step);
  }
}

TEST_CASE("the adjoint predicts the finite-difference derivative of J toward u*") {
  // d/ds J(u + s (u* - u)) at s = 0 equals sum_i dt dH/du(t_i) (u*_i - u_i)
  // up to the discretisation; for the bang-bang incentive H is linear in u,
  // so that prediction is exactly -Theta.
  for (const auto& name : test::solve_preset_names()) {
    CAPTURE(name);
    ProblemSpec spec = preset_spec(name);
    for (int iterations : {0, 3}) {
      CAPTURE(iterations);
      spec.solver.iterations = iterations;
      const std::vector<double> u = solve(spec).u;
      ControlEvaluator eval(spec);
      const auto e = eval.evaluate(u);
      REQUIRE(e);
      std::vector<double> d(u.size());
      double predicted = 0, dmax = 0;
      for (std::size_t i = 0; i < u.size(); ++i) {
        d[i] = e->u_star[i] - u[i];
        predicted += eval.dt() * e->dH_du[i] * d[i];
        dmax = std::max(dmax, std::abs(d[i]));
      }
      // Forward differences stay admissible (awareness needs u >= 0), and
      // Richardson's 2 D(s/2) - D(s) cancels the curvature term, which is
      // large along the stiff cheap-control directions. Near the heteroclinic
      // corners (fig5b) J is rough at relative 1e-8 from rounding in 1 - x, so
      // the perturbation stays well above that.
      auto slope = [&](double s) {
        std::vector<double> trial(u);
        for (std::size_t i = 0; i < u.size(); ++i) trial[i] += s * d[i];
        const auto Jt = eval.objective(trial);
        REQUIRE(Jt);
        return (*Jt - e->J) / s;
      };
      const double s = 1e-3 / dmax;
      const double fd = 2 * slope(s / 2) - slope(s);
      if (name != "fig5b") {
        CHECK(fd == doctest::Approx(predicted).epsilon(0.03));
      } else {
        // fig5b passes within ~1e-12 of the corners, where plain-coordinate
        // RK4 makes J rough at every scale a difference needs (measured:
        // quotients from -16 to 167 against an adjoint 146). Only the
        // direction is checked: J rises along u* - u.
        CHECK(predicted > 0);
        CHECK(fd > 0);
      }
      if (spec.problem == ProblemKind::incentive)
        CHECK(predicted == doctest::Approx(-e->theta).epsilon(1e-9));
    }
  }
}

TEST_CASE("Armijo takes the smallest l whose finite trial gains enough") {
  const detail::ArmijoParams p{0.5, 0.5, 50};
  SUBCASE("full step when it gains enough") {
    const auto s = detail::armijo(1.0, -2.0, p, [](double) { return 2.0; });
    REQUIRE(s);
    CHECK(s->step == 1.0);
    CHECK(s->backtracks == 0);
  }
  SUBCASE("non-finite trials are rejected like failed ones") {
    int calls = 0;
    const auto s = detail::armijo(1.0, -1.0, p, [&](double step) {
      ++calls;
      return step > 0.2 ? std::numeric_limits<double>::quiet_NaN() : 1.0 + step;
    });
    REQUIRE(s);
    CHECK(s->step == 0.125);
    CHECK(s->backtracks == 3);
    CHECK(calls == 4);
  }
  SUBCASE("insufficient gain is rejected: J - J_trial <= alpha step Theta") {
    // Gain of 0.4*step against the required 0.5*step*|Theta| = 0.5*step.
    // (Up to l = 20: by l = 50 rounding of 1 + 0.4 step alone decides.)
    const auto s =
        detail::armijo(1.0, -1.0, {0.5, 0.5, 20}, [](double step) { return 1.0 + 0.4 * step; });
    CHECK(!s);
  }
  SUBCASE("stalls after max_backtracks + 1 trials, never loops") {
    int calls = 0;
    const auto s = detail::armijo(1.0, -1.0, {0.5, 0.5, 7}, [&](double) {
      ++calls;
      return std::numeric_limits<double>::infinity();
    });
    CHECK(!s);
    CHECK(calls == 8);
  }
}

TEST_CASE("hooks: one report per iterate, and cancel stops within one iteration") {
  ProblemSpec spec = preset_spec("fig4a");
  spec.solver.iterations = 5;
  std::vector<int> seen;
  SolveHooks hooks;
  hooks.on_iteration = [&](const IterationRecord& r) { seen.push_back(r.k); };
  hooks.on_restart = [&](const Restart&) { FAIL("fig4a needs no restart"); };
  const SolveResult r = solve(spec, hooks);
  CHECK(seen == std::vector<int>{0, 1, 2, 3, 4, 5});
  CHECK(r.status == SolveStatus::iterations);

  int polls = 0;
  hooks.on_iteration = nullptr;
  hooks.cancel_requested = [&] { return ++polls > 2; };
  const SolveResult c = solve(spec, hooks);
  CHECK(c.status == SolveStatus::cancelled);
  CHECK(c.history.size() == 3);
  CHECK(c.J == c.history.back().J);
  CHECK(all_finite(c.u));
}

TEST_CASE("hooks: a stopped solve the caller discards skips the final control's passes") {
  // Both methods, and a multi-start: the same iterates either way; discarded,
  // no pass over the final control (no trajectory, gradient or continuation).
  for (const char* method : {"hill_climb", "lbfgsb", "starts"}) {
    CAPTURE(method);
    ProblemSpec spec = preset_spec("fig4a");
    spec.solver.iterations = 5;
    spec.after_horizon = 10;
    if (std::string(method) == "lbfgsb") spec.solver.method = SolverMethod::lbfgsb;
    if (std::string(method) == "starts") {
      spec.solver.starts = {spec.solver.initial_guess, spec.solver.initial_guess};
      spec.solver.threads = 1;  // the polls in one order
    }
    int polls = 0, asked = 0;
    SolveHooks hooks;
    hooks.cancel_requested = [&] { return ++polls > 2; };
    const SolveResult kept = solve(spec, hooks);
    polls = 0;
    hooks.discard_stopped = [&] { return ++asked > 0; };
    const SolveResult dropped = solve(spec, hooks);
    CHECK(asked >= 1);
    REQUIRE(kept.status == SolveStatus::cancelled);
    REQUIRE(dropped.status == SolveStatus::cancelled);
    CHECK(dropped.history.size() == kept.history.size());
    CHECK(dropped.J == kept.J);
    CHECK(dropped.u == kept.u);
    CHECK_FALSE(kept.trajectory.x.empty());
    CHECK_FALSE(kept.after.t.empty());
    CHECK(kept.gradient_norm > 0);
    CHECK(dropped.trajectory.x.empty());
    CHECK(dropped.lambda_x.empty());
    CHECK(dropped.after.t.empty());
    CHECK(dropped.gradient_norm == 0);
    // A solve that was not stopped is never asked.
    asked = 0;
    hooks.cancel_requested = nullptr;
    CHECK_FALSE(solve(spec, hooks).trajectory.x.empty());
    CHECK(asked == 0);
  }
}

TEST_CASE("hooks: u_0's states come once, before k = 0, as a solve of no iterations has them") {
  // fig4a (opinion, N = 5000) and fig2b (incentive, a sign-feedback u_0, N = 10^4), both methods.
  for (const char* name : {"fig4a", "fig2b"})
    for (SolverMethod method : {SolverMethod::hill_climb, SolverMethod::lbfgsb}) {
      CAPTURE(name);
      CAPTURE(static_cast<int>(method));
      ProblemSpec spec = preset_spec(name);
      spec.solver.method = method;
      spec.solver.iterations = 3;
      std::vector<Trajectory> seen;
      int iterates_before = -1;
      int iterates = 0;
      SolveHooks hooks;
      hooks.on_initial_states = [&](const Trajectory& t) {
        seen.push_back(t);
        iterates_before = iterates;
      };
      hooks.on_iteration = [&](const IterationRecord&) { ++iterates; };
      solve(spec, hooks);
      REQUIRE(seen.size() == 1);
      CHECK(iterates_before == 0);
      // The truth: u_0's own trajectory, the result of a hill climb of no iterations.
      ProblemSpec none = spec;
      none.solver.method = SolverMethod::hill_climb;
      none.solver.iterations = 0;
      const Trajectory full = solve(none).trajectory;
      const Trajectory& t = seen[0];
      const long N = static_cast<long>(full.t.size()) - 1;
      const long stride = (N + SolveHooks::kPreviewPoints - 2) / (SolveHooks::kPreviewPoints - 1);
      REQUIRE(t.t.size() <= static_cast<std::size_t>(SolveHooks::kPreviewPoints));
      REQUIRE(t.t.size() == static_cast<std::size_t>(N / stride + (N % stride ? 2 : 1)));
      CHECK(t.o.size() == (full.o.empty() ? 0 : t.t.size()));
      CHECK(t.t.front() == 0);
      CHECK(t.t.back() == full.t.back());
      for (std::size_t j = 0; j < t.t.size(); ++j) {
        const auto i = static_cast<std::size_t>(std::min(static_cast<long>(j) * stride, N));
        CHECK(t.t[j] == full.t[i]);
        CHECK(t.x[j] == full.x[i]);
        CHECK(t.n[j] == full.n[i]);
        if (!full.o.empty()) CHECK(t.o[j] == full.o[i]);
      }
    }
}

TEST_CASE(
    "hooks: an auto fallback to logit restarts once, and every report after it is one sequence") {
  // The reproduction: plain coordinates round onto a corner at k = 9.
  ProblemSpec spec = default_spec(ProblemKind::incentive);
  spec.game.A0 = {6, 4, 3, 3};
  spec.initial = {0.5, 0.3, 0.3};
  spec.horizon = 200;
  spec.solver.iterations = 10;
  std::vector<std::string> events;  // "k" per iterate, "restart" per restart
  std::vector<int> after_restart;
  SolveHooks hooks;
  hooks.on_iteration = [&](const IterationRecord& r) {
    events.push_back(std::to_string(r.k));
    if (std::count(events.begin(), events.end(), "restart")) after_restart.push_back(r.k);
  };
  hooks.on_restart = [&](const Restart& r) {
    events.push_back("restart");
    CHECK(r.coordinates == Coordinates::logit);
    CHECK(r.reason.find("plain coordinates") != std::string::npos);
  };
  const SolveResult r = solve(spec, hooks);
  REQUIRE(r.coordinates == Coordinates::logit);
  // One restart, and after it exactly k = 0..K, the iterates of the result.
  CHECK(std::count(events.begin(), events.end(), "restart") == 1);
  CHECK(after_restart == std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10});
  REQUIRE(r.history.size() == 11);
  for (int k = 0; k <= 10; ++k) CHECK(r.history[k].k == k);
  // The stats count the abandoned plain attempt's passes too.
  const long plain_iterates = static_cast<long>(events.size()) - 1 - 11;
  CHECK(plain_iterates > 0);
  CHECK(r.stats.backward_passes == plain_iterates + 11);
  spec.solver.coordinates = Coordinates::logit;
  const SolveResult direct = solve(spec);
  CHECK(r.stats.backward_passes > direct.stats.backward_passes);
  CHECK(r.stats.forward_passes > direct.stats.forward_passes);
  CHECK(r.J == direct.J);  // the restart is the logit solve itself
}

TEST_CASE("stop reasons: tolerance and a stalled line search") {
  ProblemSpec spec = preset_spec("fig4a");
  spec.solver.theta_tolerance = 0.1;
  const SolveResult t = solve(spec);
  CHECK(t.status == SolveStatus::tolerance);
  CHECK(std::abs(t.theta) <= 0.1);
  CHECK(std::abs(t.history[t.history.size() - 2].theta) > 0.1);

  // fig5b converges to the last digit by k = 11; no further step passes Armijo.
  const SolveResult s = solve(preset_spec("fig5b"));
  CHECK(s.status == SolveStatus::line_search_stalled);
  CHECK(std::isfinite(s.J));
  CHECK(s.J == s.history.back().J);
}

TEST_CASE("initial guesses: values of zero equal the zero guess, constant, sign feedback") {
  ProblemSpec spec = preset_spec("fig2a");
  spec.solver.iterations = 2;
  const SolveResult zero = solve(spec);
  spec.solver.initial_guess.kind = GuessKind::values;
  spec.solver.initial_guess.values.assign(10000, 0.0);
  const SolveResult values = solve(spec);
  CHECK(values.J == zero.J);

  spec.solver.initial_guess = {GuessKind::constant, 0.25, {}, std::nullopt, {}, std::nullopt};
  ControlEvaluator eval(spec);
  const auto u0 = eval.initial_guess();
  CHECK(u0 == std::vector<double>(10000, 0.25));
  CHECK(solve(spec).history[0].J == *eval.objective(u0));

  // sgn(x - x_c) with x_c = 1/(1+theta), recorded along its own trajectory.
  spec.solver.initial_guess = {GuessKind::sign_feedback, 0, {}, std::nullopt, {}, std::nullopt};
  spec.solver.iterations = 0;
  const SolveResult fb = solve(spec);
  const double x_c = 1 / 1.7;
  for (std::size_t i = 0; i < fb.u.size(); ++i)
    REQUIRE(fb.u[i] == (fb.trajectory.x[i] > x_c ? 1.0 : -1.0));
}

TEST_CASE("results: grid lengths, after-horizon continuation, switching times, no NaN") {
  const ProblemSpec spec = preset_spec("fig4b");  // cheap control: trials reach thousands
  const SolveResult r = solve(spec);
  const std::size_t N = 5000;
  CHECK(r.trajectory.t.size() == N + 1);
  CHECK(r.trajectory.o.size() == N + 1);
  CHECK(r.u.size() == N);
  CHECK(r.lambda_o.size() == N + 1);
  CHECK(r.lambda_o.back() == 0);
  for (const auto* v : {&r.trajectory.x, &r.trajectory.n, &r.trajectory.o, &r.after.x, &r.after.n,
                        &r.after.o, &r.u, &r.lambda_x, &r.lambda_n, &r.lambda_o}) {
    CHECK(all_finite(*v));
  }
  for (double x : r.trajectory.x) REQUIRE((x > 0 && x < 1));
  REQUIRE(r.after.t.size() == 5001);
  CHECK(r.after.t.front() == 50);
  CHECK(r.after.t.back() == 100);
  CHECK(r.after.x.front() == doctest::Approx(r.trajectory.x.back()).epsilon(1e-15));
  CHECK(r.after.o.front() == r.trajectory.o.back());

  const SolveResult inc = solve(preset_spec("fig2a"));
  REQUIRE(!inc.switching_times.empty());
  const auto& phi = inc.switching_function;
  for (double ts : inc.switching_times) {
    const auto i = static_cast<std::size_t>(ts / 0.01);
    REQUIRE(i + 1 < phi.size());
    CHECK(((phi[i] < 0) != (phi[i + 1] < 0)));
  }
  CHECK(inc.stats.forward_passes > inc.stats.backward_passes);
  CHECK(inc.stats.backward_passes == 41);
}

TEST_CASE("logit coordinates agree with plain where plain is accurate") {
  for (const char* name : {"fig2a", "fig4a"}) {
    CAPTURE(name);
    ProblemSpec spec = preset_spec(name);
    spec.solver.iterations = 5;
    const SolveResult plain = solve(spec);
    spec.solver.coordinates = Coordinates::logit;
    const SolveResult logit = solve(spec);
    CHECK(logit.coordinates == Coordinates::logit);
    for (std::size_t k = 0; k < plain.history.size(); ++k)
      // Two discretisations: they differ by O(dt^4) error, which grows as
      // fig4a's trajectory passes within 5e-7 of a corner.
      CHECK(logit.history[k].J == doctest::Approx(plain.history[k].J).epsilon(1e-7));
    CHECK(logit.trajectory.n.back() == doctest::Approx(plain.trajectory.n.back()).epsilon(1e-8));
  }
}

TEST_CASE("auto coordinates: a long OTOC horizon falls back to logit, never NaN") {
  // Plain RK4 rounds onto the corner (1, 1) near t = 200 and its costate
  // overflows; auto redoes the solve in logit coordinates and says so.
  ProblemSpec spec = default_spec(ProblemKind::awareness);
  spec.game.A0 = {7, 4, 3, 3};
  spec.initial = {0.5, 0.3, 0.3};
  spec.horizon = 300;
  spec.solver.iterations = 3;
  const SolveResult r = solve(spec);
  CHECK(r.coordinates == Coordinates::logit);
  REQUIRE(r.warnings.size() == 1);
  CHECK(r.warnings[0].find("logit") != std::string::npos);
  CHECK(r.history.size() == 4);
  for (std::size_t k = 0; k < r.history.size(); ++k) {
    CHECK(std::isfinite(r.history[k].theta));
    CHECK(r.history[k].theta <= 0);
    if (k > 0) CHECK(r.history[k].J >= r.history[k - 1].J);
  }
  for (const auto* v : {&r.trajectory.x, &r.trajectory.n, &r.trajectory.o, &r.u, &r.lambda_x,
                        &r.lambda_n, &r.lambda_o})
    CHECK(all_finite(*v));
  for (double x : r.trajectory.x) REQUIRE((x > 0 && x < 1));

  // Forced plain coordinates: the overflow (at u_0 here) is the status
  // `breakdown`, not an exception, and there is no iterate to report.
  spec.solver.coordinates = Coordinates::plain;
  const SolveResult p = solve(spec);
  CHECK(p.status == SolveStatus::breakdown);
  CHECK(p.breakdown.find("costate overflows in plain coordinates at iteration 0") !=
        std::string::npos);
  CHECK(!p.has_solution());
  CHECK(p.u.empty());
  CHECK(p.trajectory.x.empty());
}

TEST_CASE("a stiff problem says so, and the paper presets are far from stiff") {
  for (const auto& name : test::solve_preset_names()) {
    CAPTURE(name);
    for (const std::string& w : solve(preset_spec(name)).warnings)  // (fig5b's is J's rounding)
      CHECK(w.find("stiff") == std::string::npos);  // max ||df/dy|| dt is 0.08 (fig5b)
  }
  ProblemSpec spec = preset_spec("fig4a");
  spec.game.epsilon = 1e-4;  // strategies 10^4 times faster than the environment
  spec.solver.iterations = 1;
  spec.solver.coordinates = Coordinates::logit;
  const SolveResult r = solve(spec);
  REQUIRE(!r.warnings.empty());
  CHECK(r.warnings.back().find("stiff") != std::string::npos);
}

namespace {

// A test-only problem whose costate overflows after one step while every
// state stays sound: y' = -k u (y - 1/2), L = u + c y, u in [0, 1]. At u = 0
// the costate is c (T - t); the full step to u = 1 is accepted, and there
// k dt = 4 puts the backward RK4 (step dt) past its stability limit, so
// lambda grows fivefold a step, while the forward RK4 (step dt/2) is stable.
struct OverflowsAfterOneStep : detail::PlainCoordinates<Eigen::Matrix<double, 1, 1>> {
  static constexpr int nx = 1;
  using State = Eigen::Matrix<double, 1, 1>;
  using Jacobian = Eigen::Matrix<double, 1, 1>;
  double k = 400, c = 1e-3;
  detail::ObjectiveTerms objective{default_spec(ProblemKind::incentive)};  // no discount, no K

  State f(const State& y, double u) const { return State(-k * u * (y[0] - 0.5)); }
  Jacobian dfdy(const State&, double u) const { return Jacobian(-k * u); }
  State dfdu(const State& y, double) const { return State(-k * (y[0] - 0.5)); }
  double L(const State& y, double u, double) const { return u + c * y[0]; }
  State dLdy(const State&, double, double) const { return State(c); }
  double dLdu(const State&, double, double) const { return 1; }
  double argmax_u(const State& y, const State& lambda, double) const {
    return lambda.dot(dfdu(y, 0)) + 1 >= 0 ? 1.0 : 0.0;  // H is linear in u
  }
};

}  // namespace

TEST_CASE("a breakdown at k >= 1 keeps the last sound iterate and its passes") {
  using P = OverflowsAfterOneStep;
  ProblemSpec spec = default_spec(ProblemKind::incentive);  // solver settings only
  spec.horizon = 10;
  const Grid grid = validated_grid(spec);
  const long N = grid.intervals;
  detail::Passes<P> passes(P{}, P::State(0.3), grid.dt, N);
  const std::vector<double> u0(N, 0.0);
  std::vector<IterationRecord> reported;
  SolveHooks hooks;
  hooks.on_iteration = [&](const IterationRecord& r) { reported.push_back(r); };

  const detail::MethodOutcome out =
      detail::climb(passes, spec, u0, hooks, detail::CornerGuard::off);
  CHECK(out.status == SolveStatus::breakdown);
  CHECK(out.breakdown.find("costate overflows in plain coordinates at iteration 1") !=
        std::string::npos);
  // u_1 was reached (k = 0 was reported with its full step) and then abandoned.
  REQUIRE(reported.size() == 1);
  CHECK(reported[0].step == 1.0);
  // The result is u_0: its J and Theta, and no step from it is kept.
  REQUIRE(out.history.size() == 1);
  const IterationRecord& last = out.history.back();
  CHECK(last.k == 0);
  CHECK(!last.step);
  CHECK(last.backtracks == 0);
  CHECK(out.u == u0);
  CHECK(std::isfinite(last.J));
  CHECK(last.J == doctest::Approx(1e-3 * 0.3 * 10).epsilon(1e-12));  // y stays 0.3 at u = 0
  CHECK(std::isfinite(last.theta));
  CHECK(last.theta < 0);
  // `passes` holds u_0's forward and backward pass again, not u_1's.
  for (long i = 0; i <= N; ++i) {
    REQUIRE(passes.state_at(i)[0] == 0.3);
    REQUIRE(std::isfinite(passes.costate_at(i)[0]));
  }
  CHECK(passes.costate_at(0)[0] == doctest::Approx(1e-3 * 10).epsilon(1e-12));
  std::vector<double> u_star(N);
  CHECK(passes.direction(out.u, u_star) == last.theta);
  CHECK(passes.forward(out.u) == last.J);
  // Passes: u_0, one batch of four trials, and u_0 again; backward: u_0, the
  // overflowing u_1, and u_0 again.
  CHECK(out.forward_passes == 1 + 4 + 1);
  CHECK(out.backward_passes == 3);
}

TEST_CASE("forced plain: a breakdown at k >= 1 through solve() keeps u_{k-1}") {
  // Found by a scan of forced-plain incentive solves: u_0 = -0.5 pushes the
  // state near a corner of the box, and the costate of u_2 overflows.
  ProblemSpec spec = default_spec(ProblemKind::incentive);
  spec.game.A0 = {5, 3.5, 3, 3};
  spec.initial = {0.5, 0.3, 0.5};
  spec.horizon = 500;
  spec.solver.iterations = 30;
  spec.solver.coordinates = Coordinates::plain;
  spec.solver.initial_guess = {GuessKind::constant, -0.5, {}, std::nullopt, {}, std::nullopt};
  std::vector<IterationRecord> reported;
  SolveHooks hooks;
  hooks.on_iteration = [&](const IterationRecord& r) { reported.push_back(r); };
  hooks.on_restart = [&](const Restart&) { FAIL("forced plain never restarts"); };
  const SolveResult r = solve(spec, hooks);

  CHECK(r.status == SolveStatus::breakdown);
  CHECK(r.breakdown.find("costate overflows in plain coordinates at iteration 2") !=
        std::string::npos);
  REQUIRE(r.has_solution());
  CHECK(r.iterations_done() == 1);
  REQUIRE(r.history.size() == 2);
  CHECK(r.history[0].step);
  CHECK(!r.history[1].step);  // the step to the broken u_2 is not kept
  REQUIRE(reported.size() == 2);
  CHECK(reported[1].step);  // though it was reported as taken
  CHECK(r.J == r.history[1].J);
  CHECK(r.theta == r.history[1].theta);
  CHECK(std::isfinite(r.J));
  CHECK(std::isfinite(r.theta));
  CHECK(r.theta < 0);
  // Every array is u_1's, of full length and finite.
  const std::size_t N = 50000;
  CHECK(r.u.size() == N);
  for (const auto* v :
       {&r.trajectory.x, &r.trajectory.n, &r.lambda_x, &r.lambda_n, &r.switching_function}) {
    CHECK(v->size() == N + 1);
    CHECK(all_finite(*v));
  }
  CHECK(all_finite(r.u));
  // An independent pass of the returned control gives the returned J and Theta.
  ControlEvaluator eval(spec);
  const auto e = eval.evaluate(r.u);
  REQUIRE(e);
  CHECK(e->J == r.J);
  CHECK(e->theta == r.theta);
  // Backward passes: u_0, u_1, the overflowing u_2, and u_1 again. Forward:
  // u_0, the trials (in batches of four), and u_1 again.
  CHECK(r.stats.backward_passes == 4);
  long trials = 0;
  for (const auto& rec : reported) trials += 4 * (rec.backtracks / 4 + 1);
  CHECK(r.stats.forward_passes == 1 + trials + 1);
  CHECK(r.warnings.back().find("numerical breakdown") == 0);
}
