// Algorithm 1 of the paper (Hale et al.'s Hamiltonian-based hill climbing with
// Armijo steps) on the three control problems, and plain simulation.
#pragma once

#include <functional>

#include "otoc/result.hpp"
#include "otoc/spec.hpp"

namespace otoc {

// The solver reports through hooks and never logs. Both are optional.
struct SolveHooks {
  // Called once per iterate, k = 0..K, after J(u_k) and Theta(u_k) are known.
  std::function<void(const IterationRecord&)> on_iteration;
  // Called with u_0's states once its first forward pass is done, long
  // before the result: a consumer showing progress draws them. At most
  // kPreviewPoints grid points, evenly strided, t = 0 and T_f included.
  // Once per attempt, before its k = 0 iterate (a restart calls it again).
  std::function<void(const Trajectory&)> on_initial_states;
  static constexpr long kPreviewPoints = 2001;
  // Called when the iterates reported so far are abandoned and the solve
  // starts again at k = 0 (coordinates "auto" falling back to logit): a
  // consumer showing progress resets on it. At most once per solve.
  std::function<void(const Restart&)> on_restart;
  // Polled before every iteration, between the passes of one (each batch
  // of line-search trials), and every 2^14 grid intervals inside a pass, so
  // it takes effect within a fraction of a second however long the grid;
  // true stops with status `cancelled` and the last complete iterate (none,
  // has_solution() false, if u_0's own passes were still running). The
  // passes that give back the final control's trajectory, costate and
  // gradient still run, unless discard_stopped says otherwise. In a
  // multi-start solve it stops every start and skips those not begun, and
  // is called from one thread at a time.
  std::function<bool()> cancel_requested;
  // Asked when cancel_requested has stopped the solve: true when the caller
  // throws the result away (work to be solved again, a point nobody keeps).
  // The passes over the final control, about a second at 10^6 intervals,
  // are then skipped: the result has u, J, theta and the history, and no
  // trajectory, costate, gradient_norm or continuation.
  std::function<bool()> discard_stopped;
  // Multi-start (solver.starts): called as each start finishes, with its
  // index, from one thread at a time. The starts' own iterates are not
  // reported through on_iteration (they run side by side), nor their restarts.
  std::function<void(int, const StartOutcome&)> on_start;
};

// Throws InvalidSpec for a spec that fails validate(), and nothing else: a
// numerical failure is the status `breakdown`.
SolveResult solve(const ProblemSpec&, const SolveHooks& = {});

// Gives back what one forward and one backward pass from the final control
// determine: r's trajectory, costates, switching function and times, and the
// uncontrolled continuation, bit for bit as solve() left them. Needs what
// cannot be recomputed: r.coordinates and r.u of a result with a solution (a
// store keeps those and recomputes the rest on read). Throws InvalidSpec.
void replay(const ProblemSpec&, SolveResult& r);

// Uncontrolled (or fixed-control) dynamics on the grid t_i = i*dt.
SimulationResult simulate(const SimulationSpec&);

}  // namespace otoc
