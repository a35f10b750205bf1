// Range checks of SPEC §5, shared by every front end. Each error names its field
// as a JSON pointer ("/solver/dt") so a client can show it next to the input.
#pragma once

#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "otoc/spec.hpp"

namespace otoc {

struct FieldError {
  std::string pointer;
  std::string message;
};

// Thrown for bad input; carries every bad field found, not only the first.
class InvalidSpec : public std::invalid_argument {
 public:
  explicit InvalidSpec(std::vector<FieldError> errors);
  InvalidSpec(std::string pointer, std::string message)
      : InvalidSpec(std::vector<FieldError>{{std::move(pointer), std::move(message)}}) {}
  const std::vector<FieldError>& errors() const noexcept { return errors_; }

 private:
  std::vector<FieldError> errors_;
};

// The admissible values of one number of a spec: an interval, open or closed
// at each end, of finite numbers or of integers. Each is stated once, in the
// tables of field_bound(); validate() checks them and the codec's JSON Schema
// states them (minimum, exclusiveMinimum, ...), so the two cannot disagree.
struct Bound {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool exclusive_min = false, exclusive_max = false;
  bool integer = false;
  const char* note = nullptr;  // said after the range in the message

  bool admits(double v) const;
  // "must be a finite number > 0", "must be in the open interval (0, 1)",
  // "must be an integer in [0, 100000]", ...
  std::string message() const;
};

// The bound of the field at `pointer` of a problem spec of that kind (an
// initial guess's fields under "/solver/initial_guess", which each of
// solver.starts shares), or nullptr for a field with none but being finite.
// Rules across fields (horizon a multiple of dt, a control within u_max, one
// value per grid interval) are validate()'s alone.
const Bound* field_bound(ProblemKind, std::string_view pointer);
// The same for a simulation spec of that model; a regime request's game is
// checked as the opinion model's ("/game/...").
const Bound* field_bound(ModelKind, std::string_view pointer);

// The admissible control values of a problem (SPEC §2): [-u_max, u_max] for
// the incentive, any for propaganda, >= 0 for awareness; a simulation's fixed
// control passes u_max = infinity.
Bound control_bound(ProblemKind, double u_max);
// Whether a problem takes an initial guess of this kind (sign_feedback, a
// switching rule on x, is the incentive problem's alone).
bool takes_guess(ProblemKind, GuessKind);

inline constexpr long kMaxGridPoints = 1'000'000;
inline constexpr int kMaxIterations = 100'000;
inline constexpr int kMaxEvaluations = 1'000'000;  // solver.lbfgsb.max_evaluations
inline constexpr std::size_t kMaxStarts = 1000;    // solver.starts
inline constexpr int kMaxThreads = 256;            // solver.threads

std::vector<FieldError> validate(const ProblemSpec&);
std::vector<FieldError> validate(const SimulationSpec&);
std::vector<FieldError> validate(const Game&, const std::string& pointer = "/game");

// Validates a spec and resolves its time grid in the same walk; throws
// InvalidSpec with every bad field. solve(), simulate() and ControlEvaluator
// start here and carry the Grid, so N is derived from horizon / dt once.
Grid validated_grid(const ProblemSpec&);
Grid validated_grid(const SimulationSpec&);

// The error for a control array whose length is not the number of grid intervals.
std::string values_length_message(long intervals, std::size_t given);

// Non-fatal remarks about a game (e.g. A1 does not make defection dominant).
std::vector<std::string> warnings(const Game&);

}  // namespace otoc
