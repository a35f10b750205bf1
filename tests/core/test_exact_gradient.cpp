// The exact discrete gradient (reverse mode through the RK4 stages) against
// directional finite differences of the forward pass's own J.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <type_traits>

#include "exact_gradient.hpp"
#include "helpers.hpp"
#include "hill_climb.hpp"
#include "otoc/evaluate.hpp"
#include "problem_factory.hpp"
#include "problem_types.hpp"

using namespace otoc;

TEST_CASE("exact gradient: directional derivative matches Richardson differences") {
  for (const char* name : {"fig4a", "fig4b", "fig5a", "fig2b"}) {
    CAPTURE(name);
    ProblemSpec spec = test::preset_spec(name);
    spec.solver.iterations = 3;
    const std::vector<double> u0 = solve(spec).u;
    const Grid grid = validated_grid(spec);
    const long N = grid.intervals;
    detail::with_problem<false>(spec, [&](const auto& problem) {
      using Problem = std::decay_t<decltype(problem)>;
      detail::Passes<Problem> passes(problem, detail::initial_state<Problem>(spec), grid.dt, N);
      const double J = passes.forward(u0);
      std::vector<double> g(N);
      detail::exact_gradient(passes, u0, g);
      // A smooth direction.
      std::vector<double> d(N);
      for (long i = 0; i < N; ++i) d[i] = std::sin(0.01 * static_cast<double>(i)) * 0.5 + 0.5;
      double predicted = 0;
      for (long i = 0; i < N; ++i) predicted += g[i] * d[i];
      auto slope = [&](double s) {
        std::vector<double> t(u0);
        for (long i = 0; i < N; ++i) t[i] += s * d[i];
        return (passes.forward(t) - J) / s;
      };
      // J carries roundoff noise of 1e-10 to 1e-7 (SPEC §7), so differences
      // can confirm the gradient only to about 1e-7; complex step checks it to
      // 1e-10. At s = 1e-3 Richardson's central differences agree to 3e-7 (the
      // costate direction dt dH/du is off by 0.2-6%).
      const double s = 1e-3;
      const double fd = (4 * (slope(s / 2) + slope(-s / 2)) / 2 - (slope(s) + slope(-s)) / 2) / 3;
      CHECK(fd == doctest::Approx(predicted).epsilon(1e-6));
    });
  }
}

// A problem's own point()/apply() (the reverse sweep's partials, formed once
// per stage point and shared with the costate) against the generic adjoint
// from dfdy, dfdu, dLdy, dLdu: equal to rounding, and bit for bit where the
// generic one was what the sweep ran before (the plain incentive; the opinion
// problems keep the sums of their earlier fused adjoint, so lbfgsb's paths are
// unchanged, which test_lbfgsb's pinned pass counts see). with_control()
// re-bases a point onto another control exactly, and points() forms two
// points in two lanes with each lane's bits those of point().
TEST_CASE_TEMPLATE_DEFINE("reverse-sweep partials: the generic adjoint", P, sweep_partials) {
  std::mt19937 rng(31);
  int checked = 0;
  for (const ProblemSpec& spec : test::sample_specs(P::kind, rng)) {
    const P p(spec);
    const detail::ControlBounds b = test::sampled_bounds(spec);
    std::uniform_real_distribution<double> ctl(std::max(b.lo, -2.0), std::min(b.hi, 2.0)),
        weight(-1, 1);
    for (int rep = 0; rep < 20; ++rep) {
      const typename P::State y = test::random_state<P>(rng), v = test::random_costate<P>(rng);
      const double u = ctl(rng), other = ctl(rng), w = weight(rng);
      // The discount weight of the point's time (1 without a discount).
      const double dw = rep == 0 ? 1.0 : 0.5 + 0.5 * std::abs(weight(rng));
      const detail::GenericPoint<P> generic{p.dfdy(y, u), p.dfdu(y, u), p.dLdy(y, u, dw),
                                            p.dLdu(y, u, dw)};
      double ubar_generic = 0.25, ubar = 0.25, ubar_rebased = 0.25;
      const typename P::State expected = detail::apply_at(p, generic, v, w, ubar_generic);
      const typename P::State got = detail::apply_at(p, detail::point_at(p, y, u, dw), v, w, ubar);
      const auto rebased = detail::point_under(p, detail::point_at(p, y, other, dw), y, u, dw);
      CHECK(detail::apply_at(p, rebased, v, w, ubar_rebased) == got);
      CHECK(ubar_rebased == ubar);
      // Two points formed together (points(), two lanes) are each point()'s, bit for bit.
      const typename P::State y2 = test::random_state<P>(rng);
      const auto pair = detail::points_at(p, y2, y, u, dw, dw);
      double ubar_pair = 0.25, ubar2 = 0.25, ubar2_pair = 0.25;
      CHECK(detail::apply_at(p, pair[1], v, w, ubar_pair) == got);
      CHECK(ubar_pair == ubar);
      CHECK(detail::apply_at(p, pair[0], v, w, ubar2_pair) ==
            detail::apply_at(p, detail::point_at(p, y2, u, dw), v, w, ubar2));
      CHECK(ubar2_pair == ubar2);
      if constexpr (std::is_same_v<P, detail::IncentiveProblem>) {
        CHECK(got == expected);
        CHECK(ubar == ubar_generic);
      } else {
        const double scale = 1 + expected.cwiseAbs().maxCoeff() + std::abs(ubar_generic);
        CHECK((got - expected).cwiseAbs().maxCoeff() <= 1e-14 * scale);
        CHECK(std::abs(ubar - ubar_generic) <= 1e-14 * scale);
      }
      ++checked;
    }
  }
  CHECK(checked >= 100);
}
TEST_CASE_TEMPLATE_APPLY(sweep_partials, test::ProblemTypes);

// ControlEvaluator's sweep (what otoc bench times) is the solver's: the same
// gradient as detail::exact_gradient along a plain forward pass, with or
// without the costate, and none before a feasible staged pass.
TEST_CASE("ControlEvaluator::exact_gradient is the solver's sweep") {
  ProblemSpec spec = test::preset_spec("fig4a");
  spec.solver.iterations = 2;
  const std::vector<double> u = solve(spec).u;
  ControlEvaluator ev(spec);
  std::vector<double> g(u.size()), with_costate(u.size()), expected(u.size());
  CHECK_THROWS_AS(ev.exact_gradient(g, false), std::logic_error);
  REQUIRE(ev.objective_keeping_stages(u));
  ev.exact_gradient(g, false);
  ev.exact_gradient(with_costate, true);
  const Grid grid = validated_grid(spec);
  detail::with_problem<false>(spec, [&](const auto& problem) {
    using Problem = std::decay_t<decltype(problem)>;
    detail::Passes<Problem> passes(problem, detail::initial_state<Problem>(spec), grid.dt,
                                   grid.intervals);
    REQUIRE(*ev.objective(u) == passes.forward(u));
    detail::exact_gradient(passes, u, expected);
  });
  CHECK(g == expected);
  CHECK(with_costate == expected);
  std::vector<double> far(u.size(), 1e6);  // drives the state out of the box
  CHECK_FALSE(ev.objective_keeping_stages(far));
  CHECK_THROWS_AS(ev.exact_gradient(g, false), std::logic_error);
}
