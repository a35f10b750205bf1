// What a solve or a simulation returns: a status plus data, never NaN or Inf.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "otoc/regime.hpp"
#include "otoc/spec.hpp"

namespace otoc {

// Why a solve stopped. `breakdown` is a numerical failure (a state leaving
// the open box, an overflowing costate): the result then holds the last
// iterate that was still sound, or no iterate at all (see has_solution()).
enum class SolveStatus { iterations, tolerance, line_search_stalled, cancelled, breakdown };
const char* name(SolveStatus);

// One entry per iterate u_k, k = 0..K. `step` is beta^l taken from u_k to
// u_{k+1}; it is empty for the last iterate (no step was taken from it).
struct IterationRecord {
  int k = 0;
  double J = 0;
  double theta = 0;
  std::optional<double> step;
  int backtracks = 0;  // l of the accepted step
};

// States on the grid t_i = i*dt, i = 0..N. `o` is empty for the game model.
struct Trajectory {
  std::vector<double> t, x, n, o;
};

// The solver abandoned every iterate reported so far and starts again from
// k = 0: with coordinates "auto", the plain attempt stopped being trustworthy
// and the problem is solved anew in logit coordinates.
struct Restart {
  Coordinates coordinates = Coordinates::logit;  // of the new attempt
  std::string reason;
};

// Counted over every attempt of a solve (a restart's abandoned one included).
struct SolveStats {
  long forward_passes = 0;
  long backward_passes = 0;
  double solve_ms = 0;
};

struct SolveResult {
  Coordinates coordinates = Coordinates::plain;  // what was integrated (plain or logit)
  double J = 0;                                  // J(u_final)
  double theta = 0;                              // Theta(u_final)
  SolveStatus status = SolveStatus::iterations;
  std::string breakdown;  // status == breakdown: what broke down, in words
  std::vector<IterationRecord> history;
  Trajectory trajectory;  // under u_final, N+1 points
  std::vector<double> u;  // u_final, N values (one per interval)
  // Costate, N+1 points, in the coordinates solved in: for logit the first two
  // are lambda_xi = lambda_x x(1-x) and lambda_eta = lambda_n n(1-n).
  std::vector<double> lambda_x, lambda_n, lambda_o;
  std::vector<double> switching_function;  // incentive: phi(t_i), N+1 points
  std::vector<double> switching_times;     // incentive bang-bang: zeros of phi
  Trajectory after;                        // uncontrolled continuation
  SolveStats stats;
  std::vector<std::string> warnings;

  // False only after a breakdown at u_0: then J, theta and every array are empty.
  bool has_solution() const { return !history.empty(); }
  int iterations_done() const { return has_solution() ? history.back().k : 0; }
};

struct SimulationResult {
  Trajectory trajectory;
  std::vector<double> u;  // the fixed control, if any
  Regime regime;
  std::vector<std::string> warnings;
};

}  // namespace otoc
