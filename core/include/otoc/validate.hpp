// Range checks of SPEC §5, shared by every front end. Each error names its field
// as a JSON pointer ("/solver/dt") so a client can show it next to the input.
#pragma once

#include <stdexcept>
#include <string>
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
