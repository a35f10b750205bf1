// Single passes of the solver's discretisation for a given control: J(u), and
// the first-order information Algorithm 1 builds its direction from.
#pragma once

#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "otoc/result.hpp"
#include "otoc/spec.hpp"

namespace otoc {

struct ControlEvaluation {
  double J = 0;
  double theta = 0;            // Theta(u) <= 0
  std::vector<double> u_star;  // argmax_v H(y_i, lambda_i, v), i = 0..N-1
  std::vector<double> dH_du;   // dH/du at (y_i, lambda_i, u_i)
};

// Holds the buffers of one problem so repeated passes allocate nothing.
class ControlEvaluator {
 public:
  explicit ControlEvaluator(const ProblemSpec&);  // throws InvalidSpec
  ~ControlEvaluator();
  ControlEvaluator(ControlEvaluator&&) noexcept;
  ControlEvaluator& operator=(ControlEvaluator&&) noexcept;

  long intervals() const;
  double dt() const;
  // The spec's initial guess u_0 (sign_feedback runs its closed loop).
  std::vector<double> initial_guess();
  // One forward pass: J(u), or nullopt when u drives the state out of (0, 1).
  std::optional<double> objective(std::span<const double> u);
  // A forward and a backward pass.
  std::optional<ControlEvaluation> evaluate(std::span<const double> u);
  // The forward pass as method lbfgsb runs it: J(u) (or nullopt), keeping the
  // RK4 stage states for exact_gradient().
  std::optional<double> objective_keeping_stages(std::span<const double> u);
  // dJ/du_i, i = 0..N-1, the exact gradient of the discretised J (SPEC §7),
  // by the reverse sweep along the last objective_keeping_stages() pass (a
  // logic_error if there was none, or it was infeasible); with_costate also
  // integrates the RK4 costate in the same sweep, as lbfgsb does.
  void exact_gradient(std::span<double> grad, bool with_costate);
  // dJ/dp for every model parameter (SolveResult::sensitivities), by the
  // sensitivities' reverse sweep along the last objective() pass, which
  // must have been of u and feasible, with J its value.
  std::vector<Sensitivity> sensitivities(std::span<const double> u, double J);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace otoc
