#include "otoc/cost.hpp"

#include <algorithm>
#include <thread>

#include "otoc/result.hpp"
#include "otoc/validate.hpp"

namespace otoc {

unsigned solve_threads(const SolverOptions& o, unsigned max_threads) {
  if (o.starts.empty()) return 1;
  const unsigned hardware = std::max(1u, std::thread::hardware_concurrency());
  std::size_t t = o.threads > 0 ? static_cast<std::size_t>(o.threads) : hardware;
  t = std::min(t, o.starts.size());
  if (max_threads > 0) t = std::min<std::size_t>(t, max_threads);
  return static_cast<unsigned>(std::max<std::size_t>(t, 1));
}

SolveCost estimate_cost(const ProblemSpec& spec, unsigned max_threads) {
  const Grid grid = validated_grid(spec);
  const double N = static_cast<double>(grid.intervals);
  const double after = static_cast<double>(grid.after_intervals);
  const double K = std::max(spec.solver.iterations, 0);
  const bool opinion = model_of(spec.problem) == ModelKind::opinion;
  const double nx = opinion ? 3 : 2;
  const double state = nx * sizeof(double);  // Eigen's fixed-size vector, unpadded
  const std::size_t starts = std::max<std::size_t>(spec.solver.starts.size(), 1);

  SolveCost c;
  c.threads = solve_threads(spec.solver, max_threads);
  c.work = N * (K + 1) * static_cast<double>(starts);

  // One result's arrays (fill_solution, the continuation, the history): t
  // and each state component on N + 1 points, a costate per component, the
  // switching function of the game model, u on N, the continuation's t and
  // states, and the history's records.
  const double history_values =
      (K + 1) * (static_cast<double>(sizeof(IterationRecord)) / sizeof(double));
  c.result_values =
      (N + 1) * (1 + nx + nx + (opinion ? 0 : 1)) + N + (after + 1) * (1 + nx) + history_values;

  // One start's working set, counted off the buffers its method allocates.
  // Both: the passes' half-grid (2N + 1 states), costate and the
  // interruptible backward pass's copy (N + 1 each).
  double states = 4 * N, doubles = 0;
  if (spec.solver.method == SolverMethod::hill_climb) {
    states += 4 * (2 * N + 1);  // the line search's four trial lanes
    doubles += 6 * N;           // u_0, u, u*, the previous u, the gradient, the returned u
  } else {
    // The kept half-grid and costate, the RK4 stages and an extrapolating
    // search's spares of both (lbfgsb.hpp).
    states += (2 * N + 1) + (N + 1) + 6 * N + (2 * N + 1) + 6 * N;
    // x, grad, xp, gradp, bounds, u*, g, the direction and the Cauchy
    // point's and subspace step's vectors; the limited memory's s and y.
    doubles += 14 * N + 2.0 * spec.solver.lbfgsb.memory * N;
  }
  const double start_bytes = states * state + doubles * sizeof(double);
  const double result_bytes = c.result_values * sizeof(double);
  // Each running start holds its buffers and its result; a multi-start also
  // keeps the best result so far, and every start's guess is in the spec.
  double guess_bytes = 0;
  for (const auto& g : spec.solver.starts)
    guess_bytes += static_cast<double>(g.values.size() * sizeof(double));
  c.peak_bytes = c.threads * (start_bytes + result_bytes) +
                 (spec.solver.starts.empty() ? 0 : result_bytes) + guess_bytes +
                 static_cast<double>(starts) * sizeof(StartOutcome);
  return c;
}

}  // namespace otoc
