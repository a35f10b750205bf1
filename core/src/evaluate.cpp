#include "otoc/evaluate.hpp"

#include <cmath>
#include <stdexcept>
#include <type_traits>
#include <variant>
#include <vector>

#include "exact_gradient.hpp"
#include "hill_climb.hpp"
#include "problem_types.hpp"
#include "sensitivities.hpp"

namespace otoc {

namespace detail {
// The RK4 stage states a Passes<Problem> kept, a distinct type per problem.
// (In a named namespace: Impl below has a member of it, and in a unity build
// an anonymous one would give Impl internal linkage's types.)
template <class Problem>
struct EvaluatorStages {
  std::vector<typename Problem::State> states;
};
}  // namespace detail

struct ControlEvaluator::Impl {
  ProblemSpec spec;
  Grid grid;
  detail::for_each_problem<std::variant, detail::Passes, detail::ProblemTypes>::type passes;
  detail::for_each_problem<std::variant, detail::EvaluatorStages, detail::ProblemTypes>::type
      stages;
  std::vector<double> staged_u;  // the control of the pass the stages are of; empty if none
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
    using Problem = std::decay_t<decltype(p)>;
    return std::unique_ptr<Impl>(
        new Impl{spec, grid, make_passes(spec, grid, p), detail::EvaluatorStages<Problem>{}, {}});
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
          e.dH_du[i] =
              detail::dH_du(p.problem(), p.state_at(i), p.costate_at(i), u[i], p.weight(4 * i));
        return e;
      },
      impl_->passes);
}

std::optional<double> ControlEvaluator::objective_keeping_stages(std::span<const double> u) {
  check_length(u, intervals());
  impl_->staged_u.clear();
  const double J = std::visit(
      [&](auto& p) {
        using Problem = std::decay_t<decltype(p.problem())>;
        auto& stages = std::get<detail::EvaluatorStages<Problem>>(impl_->stages).states;
        stages.resize(6 * static_cast<std::size_t>(p.intervals()));
        return p.forward_keeping_stages(u, stages);
      },
      impl_->passes);
  if (!std::isfinite(J)) return std::nullopt;
  impl_->staged_u.assign(u.begin(), u.end());
  return J;
}

void ControlEvaluator::exact_gradient(std::span<double> grad, bool with_costate) {
  if (impl_->staged_u.empty())
    throw std::logic_error("exact_gradient needs a feasible objective_keeping_stages pass first");
  if (static_cast<long>(grad.size()) != intervals())
    throw std::logic_error("exact_gradient: grad must hold one value per interval");
  std::visit(
      [&](auto& p) {
        using Problem = std::decay_t<decltype(p.problem())>;
        const auto& stages = std::get<detail::EvaluatorStages<Problem>>(impl_->stages).states;
        detail::exact_gradient(p, impl_->staged_u, grad,
                               with_costate ? &p.costate_storage() : nullptr, &stages);
      },
      impl_->passes);
}

std::vector<Sensitivity> ControlEvaluator::sensitivities(std::span<const double> u, double J) {
  check_length(u, intervals());
  SolveResult r;
  r.u.assign(u.begin(), u.end());
  r.J = J;
  std::vector<double> grad;
  return std::visit([&](auto& p) { return detail::sensitivities(impl_->spec, p, r, grad); },
                    impl_->passes);
}

}  // namespace otoc
