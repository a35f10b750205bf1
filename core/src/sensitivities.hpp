// The sensitivities of a result (SolveResult::sensitivities): dJ/dp for the
// model's parameters by one reverse sweep of the discrete adjoint along the
// returned control's pass (exact_gradient.hpp's, with the parameters' share
// of each RK4 stage added), exact for the discretised J as its gradient is.
#pragma once

#include <cmath>
#include <vector>

#include "exact_gradient.hpp"
#include "floor.hpp"
#include "otoc/result.hpp"

namespace otoc::detail {

// The sensitivities of r's J (of the Lagrangian, with a floor: its
// multipliers' terms ride along in the sweep) at the control r.u, along the
// forward pass `passes` holds, by one reverse sweep; `grad` gets dJ/du.
template <class Problem>
std::vector<Sensitivity> sensitivities(const ProblemSpec& spec, const Passes<Problem>& passes,
                                       const SolveResult& r, std::vector<double>& grad) {
  using State = typename Problem::State;
  grad.resize(static_cast<std::size_t>(passes.intervals()));
  std::vector<State> floor;
  StateTerms<State> terms;
  if (r.constraints) {
    floor = lagrangian_terms(passes, r.constraints->multipliers, r.constraints->x_multipliers,
                             0.5 * passes.dt());
    terms = {&floor, 1.0};
  }
  State dz0;
  const ParameterAdjoint bar = parameter_gradient(passes, r.u, grad, dz0, terms);
  // dJ/dy0 from dJ/dz0: z = y, or (logit x, logit n, o).
  const State z0 = passes.state_at(0);
  auto initial = [&](int k) { return dz0[k] / Problem::plain_gradient(z0, k)[k]; };
  const double eps = spec.game.epsilon;
  const ControlBounds bounds = control_bounds(spec.problem, spec.u_max);
  auto dJ = [&](Parameter p) -> double {
    switch (p) {
      case Parameter::theta: return bar.theta;
      case Parameter::epsilon: return -bar.inv_eps / (eps * eps);  // d(1/eps)/deps
      case Parameter::gamma: return bar.gamma;
      case Parameter::A0_R: return bar.a0;  // a0 = R0 - T0, b0 = S0 - P0
      case Parameter::A0_S: return bar.b0;
      case Parameter::A0_T: return -bar.a0;
      case Parameter::A0_P: return -bar.b0;
      case Parameter::A1_R: return bar.a1;
      case Parameter::A1_S: return bar.b1;
      case Parameter::A1_T: return -bar.a1;
      case Parameter::A1_P: return -bar.b1;
      case Parameter::C1: return bar.C1;
      case Parameter::C2: return bar.C2;
      case Parameter::x0: return initial(0);
      case Parameter::n0: return initial(1);
      case Parameter::o0: return Problem::nx == 3 ? initial(Problem::nx - 1) : 0.0;
      case Parameter::u_max: {
        // The active bounds' multipliers: dJ/du_i >= 0 on the upper, <= 0 on the lower.
        double sum = 0;
        for (std::size_t i = 0; i < r.u.size(); ++i) {
          if (r.u[i] >= bounds.hi) sum += grad[i];
          if (r.u[i] <= bounds.lo) sum -= grad[i];
        }
        return sum;
      }
    }
    return 0;
  };
  std::vector<Sensitivity> out;
  for (Parameter p : kParameters) {
    if (!has_parameter(spec.problem, p)) continue;
    Sensitivity s;
    s.parameter = p;
    s.value = parameter_value(spec, p);
    s.dJ = dJ(p);
    if (!std::isfinite(s.dJ)) return {};  // an overflowing adjoint: no sensitivities
    if (s.value != 0 && r.J != 0) s.elasticity = s.value / r.J * s.dJ;
    out.push_back(s);
  }
  return out;
}

}  // namespace otoc::detail
