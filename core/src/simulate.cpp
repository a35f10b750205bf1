#include "simulate.hpp"

#include <Eigen/Core>
#include <cmath>
#include <limits>

#include "model.hpp"
#include "otoc/solver.hpp"
#include "otoc/validate.hpp"

namespace otoc {
namespace detail {
namespace {

using Z = Eigen::Vector3d;  // (xi, eta, o); o unused by the game model

struct LogitModel {
  ModelKind model;
  GameTerms terms;
  double theta, gamma, inv_eps;
  const FixedControl* control;
  ControlGain gain;

  Z rate(const Z& z, double u) const {
    const double x = sigmoid(z[0]), cx = sigmoid(-z[0]);
    const double n = sigmoid(z[1]);
    Z dz;
    dz[1] = -1 + (1 + theta) * x;
    if (model == ModelKind::game) {
      const double w = control ? gain.w(x, n) : 0.0;
      dz[0] = (terms.g(x, cx, n) + w * u) * inv_eps;
      dz[2] = 0;
      return dz;
    }
    const double o = z[2];
    dz[0] = terms.g(x, cx, o) * inv_eps;
    const bool awareness = control && control->problem == ProblemKind::awareness;
    const bool propaganda = control && control->problem == ProblemKind::propaganda;
    dz[2] = -(gamma + (awareness ? u : 0.0)) * (o - n) + (propaganda ? o * (1 - o) * u : 0.0);
    return dz;
  }
};

}  // namespace

Trajectory integrate_model(ModelKind model, const Game& game, const InitialState& initial,
                           double t0, double dt, long intervals, const FixedControl* control) {
  return integrate_model(model, game, LogitState{logit(initial.x), logit(initial.n), initial.o}, t0,
                         dt, intervals, control);
}

Trajectory integrate_model(ModelKind model, const Game& game, const LogitState& initial, double t0,
                           double dt, long intervals, const FixedControl* control) {
  const LogitModel m{model,
                     GameTerms(game),
                     game.theta,
                     game.gamma,
                     1 / game.epsilon,
                     control,
                     ControlGain(control ? control->target : PayoffEntry::R0)};
  const bool opinion = model == ModelKind::opinion;
  const auto points = static_cast<std::size_t>(intervals + 1);
  Trajectory tr;
  tr.t.resize(points);
  tr.x.resize(points);
  tr.n.resize(points);
  if (opinion) tr.o.resize(points);

  Z z{initial.xi, initial.eta, opinion ? initial.o : 0.0};
  auto record = [&](long i) {
    tr.t[i] = t0 + static_cast<double>(i) * dt;
    tr.x[i] = open_unit(sigmoid(z[0]));
    tr.n[i] = open_unit(sigmoid(z[1]));
    if (opinion) tr.o[i] = z[2];
  };
  record(0);
  const double h = 0.5 * dt;
  for (long i = 0; i < intervals; ++i) {
    const double u = control ? control->values[i] : 0.0;
    for (int s = 0; s < 2; ++s) {
      const Z k1 = m.rate(z, u);
      const Z k2 = m.rate(z + 0.5 * h * k1, u);
      const Z k3 = m.rate(z + 0.5 * h * k2, u);
      const Z k4 = m.rate(z + h * k3, u);
      z += (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    if (opinion && !(z[2] > 0 && z[2] < 1))
      throw InvalidSpec("/control/values",
                        "the control drives the opinion o out of (0, 1) at t = " +
                            std::to_string(t0 + static_cast<double>(i + 1) * dt));
    record(i + 1);
  }
  return tr;
}

}  // namespace detail

SimulationResult simulate(const SimulationSpec& spec) {
  if (auto errors = validate(spec); !errors.empty()) throw InvalidSpec(std::move(errors));
  const long N = grid_intervals(spec.horizon, spec.dt);
  SimulationResult r;
  r.trajectory = detail::integrate_model(spec.model, spec.game, spec.initial, 0.0, spec.dt, N,
                                         spec.control ? &*spec.control : nullptr);
  if (spec.control) r.u = spec.control->values;
  r.regime = classify(spec.game);
  r.warnings = warnings(spec.game);
  return r;
}

}  // namespace otoc
