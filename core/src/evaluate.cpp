#include "otoc/evaluate.hpp"

#include <cmath>
#include <variant>

#include "hill_climb.hpp"
#include "problem_types.hpp"

namespace otoc {

struct ControlEvaluator::Impl {
  ProblemSpec spec;
  Grid grid;
  detail::for_each_problem<std::variant, detail::Passes, detail::ProblemTypes>::type passes;
};

namespace {
template <class Problem>
detail::Passes<Problem> make_passes(const ProblemSpec& spec, const Grid& grid, const Problem& p) {
  return detail::Passes<Problem>(p, detail::initial_state<Problem>(spec), grid.dt, grid.intervals);
}
void check_length(std::span<const double> u, long N) {
  if (static_cast<long>(u.size()) != N)
    throw InvalidSpec("/control/values", values_length_message(N, u.size()));
}
}  // namespace

ControlEvaluator::ControlEvaluator(const ProblemSpec& spec) {
  const Grid grid = validated_grid(spec);
  // auto evaluates in plain coordinates: a single pass has nothing to fall back from.
  const bool logit = spec.solver.coordinates == Coordinates::logit;
  impl_ = detail::with_problem(spec, logit, [&](const auto& p) {
    return std::unique_ptr<Impl>(new Impl{spec, grid, make_passes(spec, grid, p)});
  });
}
ControlEvaluator::~ControlEvaluator() = default;
ControlEvaluator::ControlEvaluator(ControlEvaluator&&) noexcept = default;
ControlEvaluator& ControlEvaluator::operator=(ControlEvaluator&&) noexcept = default;

long ControlEvaluator::intervals() const { return impl_->grid.intervals; }
double ControlEvaluator::dt() const { return impl_->grid.dt; }

std::vector<double> ControlEvaluator::initial_guess() {
  return std::visit([&](auto& p) { return detail::initial_guess(impl_->spec, p); }, impl_->passes);
}

std::optional<double> ControlEvaluator::objective(std::span<const double> u) {
  check_length(u, intervals());
  const double J = std::visit([&](auto& p) { return p.forward(u); }, impl_->passes);
  if (!std::isfinite(J)) return std::nullopt;
  return J;
}

std::optional<ControlEvaluation> ControlEvaluator::evaluate(std::span<const double> u) {
  const auto J = objective(u);
  if (!J) return std::nullopt;
  return std::visit(
      [&](auto& p) {
        const long N = p.intervals();
        ControlEvaluation e;
        e.J = *J;
        e.u_star.resize(N);
        e.dH_du.resize(N);
        p.backward(u);
        e.theta = p.direction(u, e.u_star);
        for (long i = 0; i < N; ++i)
          e.dH_du[i] = detail::dH_du(p.problem(), p.state_at(i), p.costate_at(i), u[i]);
        return e;
      },
      impl_->passes);
}

}  // namespace otoc
