// The exact discrete gradient (reverse mode through the RK4 stages) against
// directional finite differences of the forward pass's own J.
#include <doctest/doctest.h>

#include <cmath>

#include "exact_gradient.hpp"
#include "helpers.hpp"
#include "hill_climb.hpp"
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
