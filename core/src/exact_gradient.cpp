// The exact gradient's reverse sweep for every problem type, instantiated
// here and nowhere else (exact_gradient.hpp declares them extern), so that
// this one file can be compiled at -O3 (core/CMakeLists.txt). Measured at
// N = 5,000: GCC 12 at -O2 keeps the sweep's small fixed loops rolled and its
// stage partials on the stack, and the sweep with the costate takes 0.52 ms
// against a forward pass's 0.35 ms; at -O3 (complete peeling of those loops,
// and vectorising with the dynamic cost model) 0.29 ms, with 21% fewer
// instructions and the same bits (no reassociation, no contraction on x86-64
// without FMA: the tests' pinned lbfgsb paths and bitwise checks see it).
// The rest of the core stays at -O2, where -O3 makes the multi-lane forward
// trials slower (cmake/flags.cmake).
#include "exact_gradient.hpp"

#include <tuple>
#include <type_traits>

namespace otoc::detail {

// The macro's list is the one list of problem types, in its order.
struct End {};
template <class List>
struct with_end;
template <class... Ps>
struct with_end<std::tuple<Ps...>> {
  using type = std::tuple<Ps..., End>;
};
#define OTOC_LISTED(P) P,
static_assert(std::is_same_v<with_end<ProblemTypes>::type,
                             std::tuple<OTOC_EVERY_PROBLEM_TYPE(OTOC_LISTED) End>>,
              "OTOC_EVERY_PROBLEM_TYPE must list exactly ProblemTypes");
#undef OTOC_LISTED

#define OTOC_INSTANTIATE_SWEEP(P) template OTOC_SWEEP_OF(P) template OTOC_PARAMETER_SWEEP_OF(P)
OTOC_EVERY_PROBLEM_TYPE(OTOC_INSTANTIATE_SWEEP)
#undef OTOC_INSTANTIATE_SWEEP

}  // namespace otoc::detail
