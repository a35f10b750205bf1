// The test side of the one list of problem types (core/src/problem_types.hpp),
// after Crocoddyl's unittest/factory: for any problem type P it makes random
// instances, states, costates and admissible controls. A check written as a
// template over P and applied to ProblemTypes (TEST_CASE_TEMPLATE_APPLY) runs
// on every type the solver can be handed, so none can be left out, and a new
// problem type is tested by adding it to that list.
#pragma once

#include <doctest/doctest.h>

#include <algorithm>
#include <random>
#include <string>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "otoc/validate.hpp"
#include "problem_types.hpp"

namespace otoc::test {

using detail::ProblemTypes;

// The logit-coordinate types of the list, for checks that compare a type with
// its plain counterpart ProblemType<P::kind, false>.
template <class... Ps>
auto logit_types(const std::tuple<Ps...>*) -> decltype(std::tuple_cat(
    std::declval<std::conditional_t<Ps::logit, std::tuple<Ps>, std::tuple<>>>()...));
using LogitProblemTypes = decltype(logit_types(static_cast<const ProblemTypes*>(nullptr)));

// The objective's variants (SPEC §8) each sampled problem is checked in: the
// paper's n^2, other powers (concave, linear, convex), log n, a discount, a
// terminal reward, and all at once.
inline std::vector<ProblemSpec> objective_variants(const ProblemSpec& base, std::mt19937& rng) {
  std::uniform_real_distribution<double> power(0.3, 3), rate(0.02, 0.5), weight(0.2, 3);
  std::vector<ProblemSpec> out(7, base);
  out[1].reward.p = power(rng);
  out[2].reward.p = 1;
  out[3].reward.kind = RewardKind::log;
  out[4].discount = rate(rng);
  out[5].terminal = weight(rng);
  out[6].reward.p = power(rng), out[6].discount = rate(rng), out[6].terminal = weight(rng);
  return out;
}

// The objective of a spec in words, for a failing check's context.
inline std::string objective_text(const ProblemSpec& s) {
  return std::string(name(s.reward.kind)) + " p=" + std::to_string(s.reward.p) +
         " rho=" + std::to_string(s.discount) + " K=" + std::to_string(s.terminal);
}

// Random valid specs of a kind, from its defaults, covering its variants: for
// the incentive every control target, each bang-bang (C2 = 0) and with C2 > 0;
// each in every objective variant.
inline std::vector<ProblemSpec> sample_specs(ProblemKind kind, std::mt19937& rng) {
  std::uniform_real_distribution<double> pay(-3, 8), pos(0.2, 2);
  auto random = [&] {
    ProblemSpec s = default_spec(kind);
    s.game.A0 = {pay(rng), pay(rng), pay(rng), pay(rng)};
    s.game.A1 = {pay(rng), pay(rng), pay(rng), pay(rng)};
    s.game.theta = pos(rng);
    s.game.gamma = pos(rng);
    s.game.epsilon = pos(rng);
    s.C1 = pos(rng);
    s.C2 = pos(rng);
    s.u_max = pos(rng);
    return s;
  };
  std::vector<ProblemSpec> specs;
  if (kind == ProblemKind::incentive) {
    for (int t = 0; t < 8; ++t)
      for (bool bang_bang : {true, false}) {
        ProblemSpec s = random();
        s.target = PayoffEntry(t);
        if (bang_bang) s.C2 = 0;
        specs.push_back(s);
      }
  } else {
    for (int rep = 0; rep < 8; ++rep) specs.push_back(random());
  }
  std::vector<ProblemSpec> all;
  for (const ProblemSpec& s : specs)
    for (const ProblemSpec& v : objective_variants(s, rng)) all.push_back(v);
  for (const ProblemSpec& s : all) REQUIRE(validate(s).empty());
  return all;
}

// Random states in P's coordinates: plain components in (0.05, 0.95); logit
// ones (xi, eta) far out too, where x(1-x) is 1e-9 and plain would round.
template <class P>
typename P::State random_state(std::mt19937& rng) {
  std::uniform_real_distribution<double> unit(0.05, 0.95), far(-20, 20);
  typename P::State y;
  for (int i = 0; i < P::nx; ++i) y[i] = (P::logit && i < 2) ? far(rng) : unit(rng);
  return y;
}

template <class P>
typename P::State random_costate(std::mt19937& rng) {
  std::uniform_real_distribution<double> lam(-5, 5);
  typename P::State l;
  for (int i = 0; i < P::nx; ++i) l[i] = lam(rng);
  return l;
}

// The admissible controls of a spec (the core's control_bounds, which
// validation uses too), cut to [-50, 50] where unbounded so they can be sampled.
inline detail::ControlBounds sampled_bounds(const ProblemSpec& s) {
  const detail::ControlBounds b = detail::control_bounds(s.problem, s.u_max);
  return {std::max(b.lo, -50.0), std::min(b.hi, 50.0)};
}

}  // namespace otoc::test
