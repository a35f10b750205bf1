// The exact discrete gradient (exact_gradient.hpp) against complex-step
// differentiation of the forward pass, for every problem type of the one list.
// f and L are templates on the scalar, so the same problem code runs on
// std::complex<double>: Im J(u + i h e_k) / h is dJ/du_k to machine precision
// (no subtraction, so none of the roundoff noise that limits finite
// differences to about 1e-7, SPEC §7). The complex forward pass below is
// checked to be the solver's own forward pass: at S = double it reproduces
// Passes::forward bit for bit.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <random>
#include <vector>

#include "exact_gradient.hpp"
#include "helpers.hpp"
#include "hill_climb.hpp"
#include "passes.hpp"
#include "problem_factory.hpp"
#include "scalar_pass.hpp"

using namespace otoc;
using namespace otoc::detail;
using test::ProblemTypes;

namespace {

using Complex = std::complex<double>;

template <class P>
Vec<Complex, P::nx> complexified(const typename P::State& y) {
  return y.template cast<Complex>();
}

// Im J(u + i step d) / step, the directional derivative along d.
template <class P>
double complex_step(const P& p, const typename P::State& y0, const std::vector<double>& u,
                    const std::vector<double>& d, double dt) {
  const double step = 1e-30;
  std::vector<Complex> uc(u.size());
  for (std::size_t i = 0; i < u.size(); ++i) uc[i] = Complex(u[i], step * d[i]);
  return forward_J<Complex>(p, complexified<P>(y0), uc, dt).imag() / step;
}

double max_abs(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

}  // namespace

TEST_CASE_TEMPLATE_DEFINE("exact gradient equals the complex-step gradient to 1e-12", P,
                          complex_step_gradient) {
  std::mt19937 rng(12);
  const long N = 24;
  const double dt = 0.05;
  int checked = 0;
  for (const ProblemSpec& spec : test::sample_specs(P::kind, rng)) {
    CAPTURE(name(spec.target));
    const P p(spec);
    const detail::ControlBounds b = test::sampled_bounds(spec);
    std::uniform_real_distribution<double> ctl(std::max(b.lo, -2.0), std::min(b.hi, 2.0));
    const typename P::State y0 = test::random_state<P>(rng);
    std::vector<double> u(N);
    for (double& ui : u) ui = ctl(rng);

    Passes<P> passes(p, y0, dt, N);
    const double J = passes.forward(u);
    if (!std::isfinite(J)) continue;  // a random game that left the box
    // The scalar-generic pass is the solver's pass, bit for bit.
    REQUIRE(forward_J<double>(p, y0, u, dt) == J);
    std::vector<double> g(N);
    exact_gradient(passes, u, g);

    std::vector<double> cs(N), e(N, 0.0);
    for (long k = 0; k < N; ++k) {
      e[k] = 1;
      cs[k] = complex_step(p, y0, u, e, dt);
      e[k] = 0;
    }
    const double scale = max_abs(cs);
    REQUIRE(scale > 0);
    std::vector<double> err(N);
    for (long k = 0; k < N; ++k) err[k] = g[k] - cs[k];
    CHECK(max_abs(err) <= 1e-12 * scale);
    ++checked;
  }
  CHECK(checked >= 6);
}
TEST_CASE_TEMPLATE_APPLY(complex_step_gradient, ProblemTypes);

// The L-BFGS-B sweep: the gradient from the stages the forward pass kept is
// the recomputing sweep's bit for bit (same stage states, same arithmetic),
// and the costate it integrates alongside is Passes::backward's to rounding.
TEST_CASE_TEMPLATE_DEFINE("fused reverse sweep: kept stages and costate", P, fused_sweep) {
  std::mt19937 rng(7);
  const long N = 24;
  const double dt = 0.05;
  int checked = 0;
  for (const ProblemSpec& spec : test::sample_specs(P::kind, rng)) {
    const P p(spec);
    const detail::ControlBounds b = test::sampled_bounds(spec);
    std::uniform_real_distribution<double> ctl(std::max(b.lo, -2.0), std::min(b.hi, 2.0));
    const typename P::State y0 = test::random_state<P>(rng);
    std::vector<double> u(N);
    for (double& ui : u) ui = ctl(rng);
    Passes<P> passes(p, y0, dt, N);
    std::vector<typename P::State> stages(6 * N), lambda(N + 1);
    const double J = passes.forward_keeping_stages(u, stages);
    if (!std::isfinite(J)) continue;
    REQUIRE(passes.forward(u) == J);  // keeping the stages changes nothing
    std::vector<double> g(N), fused(N);
    exact_gradient(passes, u, g);
    exact_gradient(passes, u, fused, &lambda, &stages);
    CHECK(fused == g);
    passes.backward(u);
    double scale = 0, err = 0;
    for (long i = 0; i <= N; ++i) {
      scale = std::max(scale, passes.costate_at(i).cwiseAbs().maxCoeff());
      err = std::max(err, (lambda[i] - passes.costate_at(i)).cwiseAbs().maxCoeff());
    }
    CHECK(err <= 1e-13 * scale);
    ++checked;
  }
  CHECK(checked >= 6);
}
TEST_CASE_TEMPLATE_APPLY(fused_sweep, ProblemTypes);

// On the presets' own grids and controls (after a few Algorithm 1 iterations,
// so u is not a constant), in both coordinates: the directional derivative
// along a smooth direction.
TEST_CASE("exact gradient on the presets: directional complex step to 1e-10") {
  for (const char* name : {"fig2b", "fig4a", "fig4b", "fig5a", "fig5b"})
    for (bool logit : {false, true}) {
      CAPTURE(name);
      CAPTURE(logit);
      ProblemSpec spec = test::preset_spec(name);
      spec.solver.iterations = 3;
      const std::vector<double> u = solve(spec).u;
      const Grid grid = validated_grid(spec);
      const long N = grid.intervals;
      with_problem(spec, logit, [&](const auto& problem) {
        using Problem = std::decay_t<decltype(problem)>;
        const auto y0 = initial_state<Problem>(spec);
        Passes<Problem> passes(problem, y0, grid.dt, N);
        const double J = passes.forward(u);
        REQUIRE(std::isfinite(J));
        REQUIRE(forward_J<double>(problem, y0, u, grid.dt) == J);
        std::vector<double> g(N), d(N);
        exact_gradient(passes, u, g);
        double predicted = 0, magnitude = 0;
        for (long i = 0; i < N; ++i) {
          d[i] = std::sin(0.01 * static_cast<double>(i)) * 0.5 + 0.5;
          predicted += g[i] * d[i];
          magnitude += std::abs(g[i] * d[i]);
        }
        const double cs = complex_step(problem, y0, u, d, grid.dt);
        CHECK(std::abs(predicted - cs) <= 1e-10 * magnitude);
      });
    }
}
