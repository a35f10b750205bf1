// The one list of every problem type. with_problem() picks from it, the
// evaluator holds a Passes of each, simulation integrates through it, and the
// tests check each type on it (tests/core/problem_factory.hpp), so a type that
// is solved is a type that is tested. A new problem type is added here.
#pragma once

#include <array>
#include <cstddef>
#include <tuple>

#include "logit_problems.hpp"
#include "problems.hpp"

namespace otoc::detail {

using ProblemTypes = std::tuple<IncentiveProblem, PropagandaProblem, AwarenessProblem,
                                IncentiveLogit, PropagandaLogit, AwarenessLogit>;

// Applies a template to every problem type: std::variant<Passes<P>...>, say.
template <template <class...> class Outer, template <class> class Inner, class List>
struct for_each_problem;
template <template <class...> class Outer, template <class> class Inner, class... Ps>
struct for_each_problem<Outer, Inner, std::tuple<Ps...>> {
  using type = Outer<Inner<Ps>...>;
};

// The position in ProblemTypes of the type solving `kind` in the given
// coordinates, or the list's length if there is none.
template <class... Ps>
constexpr std::size_t index_in(const std::tuple<Ps...>*, ProblemKind kind, bool logit) {
  constexpr std::array<ProblemKind, sizeof...(Ps)> kinds{Ps::kind...};
  constexpr std::array<bool, sizeof...(Ps)> logits{Ps::logit...};
  for (std::size_t i = 0; i < sizeof...(Ps); ++i)
    if (kinds[i] == kind && logits[i] == logit) return i;
  return sizeof...(Ps);
}
constexpr std::size_t problem_index(ProblemKind kind, bool logit) {
  return index_in(static_cast<const ProblemTypes*>(nullptr), kind, logit);
}

// Every problem kind is solved in both coordinates, by exactly one type each.
constexpr bool every_kind_has_its_types() {
  std::size_t found = 0;
  for (ProblemKind kind : kProblemKinds)
    for (bool logit : {false, true})
      found += problem_index(kind, logit) < std::tuple_size_v<ProblemTypes> ? 1 : 0;
  return found == std::tuple_size_v<ProblemTypes> && found == 2 * std::size(kProblemKinds);
}
static_assert(every_kind_has_its_types(),
              "ProblemTypes must hold one plain and one logit type for every ProblemKind");

// The type solving `kind` in the given coordinates.
template <ProblemKind kind, bool logit>
using ProblemType = std::tuple_element_t<problem_index(kind, logit), ProblemTypes>;

template <bool logit, std::size_t K = 0, class Fn>
decltype(auto) with_problem_of_kind(const ProblemSpec& spec, Fn& fn) {
  constexpr ProblemKind kind = kProblemKinds[K];
  if constexpr (K + 1 < std::size(kProblemKinds))
    if (spec.problem != kind) return with_problem_of_kind<logit, K + 1>(spec, fn);
  return fn(ProblemType<kind, logit>(spec));
}

// Calls fn(problem) with the problem type of a spec in the coordinates given
// at compile time: the one place where runtime choices become types.
template <bool logit, class Fn>
decltype(auto) with_problem(const ProblemSpec& spec, Fn&& fn) {
  return with_problem_of_kind<logit>(spec, fn);
}
// The same with the coordinates chosen at run time.
template <class Fn>
decltype(auto) with_problem(const ProblemSpec& spec, bool logit, Fn&& fn) {
  return logit ? with_problem<true>(spec, fn) : with_problem<false>(spec, fn);
}

}  // namespace otoc::detail
