#include "otoc/validate.hpp"

#include <cmath>
#include <sstream>

#include "problems.hpp"

namespace otoc {
namespace {

// Numbers in messages as a person writes them: 1, not 1.000000.
std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

std::string summary(const std::vector<FieldError>& errors) {
  std::ostringstream s;
  for (std::size_t i = 0; i < errors.size(); ++i)
    s << (i ? "; " : "") << errors[i].pointer << ": " << errors[i].message;
  return s.str();
}

// Admissible control values of a problem (SPEC §2), with the words for a bad one.
struct ControlRange {
  detail::ControlBounds bounds;
  std::string text;
  bool admits(double v) const { return std::isfinite(v) && v >= bounds.lo && v <= bounds.hi; }
};

// u_max = infinity for a simulation's fixed control, which no u_max bounds.
ControlRange control_range(ProblemKind kind, double u_max) {
  const detail::ControlBounds b = detail::control_bounds(kind, u_max);
  if (kind == ProblemKind::incentive && std::isfinite(u_max))
    return {b, "must be in [-u_max, u_max] = [" + num(b.lo) + ", " + num(b.hi) + "]"};
  return {b, b.lo == 0 ? "must be a finite number >= 0" : "must be a finite number"};
}

// Collects errors as a spec is walked; each check names its field.
class Checker {
 public:
  std::vector<FieldError> errors;

  void add(std::string pointer, std::string message) {
    errors.push_back({std::move(pointer), std::move(message)});
  }
  void finite(const std::string& ptr, double v) {
    if (!std::isfinite(v)) add(ptr, "must be a finite number");
  }
  void positive(const std::string& ptr, double v) {
    if (!(v > 0) || !std::isfinite(v)) add(ptr, "must be a finite number > 0");
  }
  void non_negative(const std::string& ptr, double v) {
    if (!(v >= 0) || !std::isfinite(v)) add(ptr, "must be a finite number >= 0");
  }
  void open_unit(const std::string& ptr, double v) {
    if (!(v > 0 && v < 1)) add(ptr, "must be in the open interval (0, 1)");
  }
  // A control given as one value per grid interval (N of them), each admissible.
  void control_values(const std::string& ptr, const std::vector<double>& values, long N,
                      const ControlRange& range) {
    if (N > 0 && static_cast<long>(values.size()) != N)
      return add(ptr, values_length_message(N, values.size()));
    for (std::size_t i = 0; i < values.size(); ++i)
      if (!range.admits(values[i])) {
        add(ptr + "/" + std::to_string(i), range.text);
        return;  // one is enough to point at; a million would not help
      }
  }
  // A horizon must be a positive multiple of dt with at most kMaxGridPoints intervals.
  long grid(const std::string& ptr, double horizon, double dt, bool dt_ok) {
    if (!(horizon > 0) || !std::isfinite(horizon)) {
      add(ptr, "must be a finite number > 0");
      return -1;
    }
    if (!dt_ok) return -1;
    const double ratio = horizon / dt;
    if (ratio > static_cast<double>(kMaxGridPoints) + 0.5) {
      add(ptr, "gives " + (ratio < 1e18 ? std::to_string(std::lround(ratio)) : "over 10^18") +
                   " grid intervals at this dt; at most 1000000 are allowed");
      return -1;
    }
    const long N = grid_intervals(horizon, dt);
    if (N < 1) add(ptr, "must be a whole multiple of dt");
    return N;
  }
};

void check_payoffs(Checker& c, const std::string& ptr, const Payoffs& p) {
  const double v[] = {p.R, p.S, p.T, p.P};
  for (int i = 0; i < 4; ++i) c.finite(ptr + "/" + std::to_string(i), v[i]);
}

void check_game(Checker& c, const Game& g, const std::string& ptr, bool opinion) {
  check_payoffs(c, ptr + "/A0", g.A0);
  check_payoffs(c, ptr + "/A1", g.A1);
  c.positive(ptr + "/theta", g.theta);
  if (opinion) c.positive(ptr + "/gamma", g.gamma);
  c.positive(ptr + "/epsilon", g.epsilon);
}

void check_initial(Checker& c, const InitialState& s, bool opinion) {
  c.open_unit("/initial/x", s.x);
  c.open_unit("/initial/n", s.n);
  if (opinion) c.open_unit("/initial/o", s.o);
}

// The checks of a problem spec; fills `grid` as far as the spec allows.
std::vector<FieldError> check(const ProblemSpec& s, Grid& grid) {
  Checker c;
  const bool opinion = model_of(s.problem) == ModelKind::opinion;
  check_game(c, s.game, "/game", opinion);
  check_initial(c, s.initial, opinion);
  c.positive("/objective/C1", s.C1);
  if (opinion) {
    c.positive("/objective/C2", s.C2);
  } else {
    c.non_negative("/objective/C2", s.C2);
    c.positive("/control/u_max", s.u_max);
  }

  const SolverOptions& o = s.solver;
  const bool dt_ok = o.dt > 0 && std::isfinite(o.dt);
  if (!dt_ok) c.add("/solver/dt", "must be a finite number > 0");
  const long N = c.grid("/horizon", s.horizon, o.dt, dt_ok);
  grid.dt = o.dt;
  grid.intervals = N;
  if (s.after_horizon != 0)
    grid.after_intervals = c.grid("/after_horizon", s.after_horizon, o.dt, dt_ok);
  if (o.iterations < 0 || o.iterations > kMaxIterations)
    c.add("/solver/iterations", "must be an integer in [0, 100000]");
  if (!(o.alpha > 0 && o.alpha < 1)) c.add("/solver/alpha", "must be in the open interval (0, 1)");
  if (!(o.beta > 0 && o.beta < 1)) c.add("/solver/beta", "must be in the open interval (0, 1)");
  c.non_negative("/solver/theta_tolerance", o.theta_tolerance);
  if (o.max_backtracks < 0 || o.max_backtracks > 1000)
    c.add("/solver/max_backtracks", "must be an integer in [0, 1000]");

  const ControlRange range = control_range(s.problem, s.u_max);
  auto check_guess = [&](const InitialGuess& g, const std::string& gp) {
    switch (g.kind) {
      case GuessKind::zero: break;
      case GuessKind::constant:
        if (!range.admits(g.value)) c.add(gp + "/value", range.text);
        break;
      case GuessKind::sign_feedback:
        if (s.problem != ProblemKind::incentive)
          c.add(gp + "/type", "sign_feedback is defined for the incentive problem only");
        break;
      case GuessKind::values: c.control_values(gp + "/values", g.values, N, range); break;
    }
    if (g.threshold) {
      if (g.kind != GuessKind::sign_feedback)
        c.add(gp + "/threshold", "only the \"sign_feedback\" initial guess takes a threshold");
      else
        c.open_unit(gp + "/threshold", *g.threshold);
    }
  };
  check_guess(o.initial_guess, "/solver/initial_guess");
  if (o.starts.size() > kMaxStarts)
    c.add("/solver/starts", "may hold at most " + std::to_string(kMaxStarts) + " initial guesses");
  else
    for (std::size_t i = 0; i < o.starts.size(); ++i)
      check_guess(o.starts[i], "/solver/starts/" + std::to_string(i));
  if (o.threads < 0 || o.threads > kMaxThreads)
    c.add("/solver/threads", "must be an integer in [0, " + std::to_string(kMaxThreads) +
                                 "] (0: one per hardware thread)");

  const LbfgsbOptions& l = o.lbfgsb;
  if (l.memory < 1 || l.memory > 100)
    c.add("/solver/lbfgsb/memory", "must be an integer in [1, 100]");
  c.non_negative("/solver/lbfgsb/gradient_tolerance", l.gradient_tolerance);
  c.non_negative("/solver/lbfgsb/f_tolerance", l.f_tolerance);
  if (l.max_evaluations < 1 || l.max_evaluations > kMaxEvaluations)
    c.add("/solver/lbfgsb/max_evaluations",
          "must be an integer in [1, " + std::to_string(kMaxEvaluations) + "]");
  return c.errors;
}

std::vector<FieldError> check(const SimulationSpec& s, Grid& grid) {
  Checker c;
  const bool opinion = s.model == ModelKind::opinion;
  check_game(c, s.game, "/game", opinion);
  check_initial(c, s.initial, opinion);
  const bool dt_ok = s.dt > 0 && std::isfinite(s.dt);
  if (!dt_ok) c.add("/dt", "must be a finite number > 0");
  const long N = c.grid("/horizon", s.horizon, s.dt, dt_ok);
  grid.dt = s.dt;
  grid.intervals = N;
  if (s.control) {
    const FixedControl& fc = *s.control;
    if (model_of(fc.problem) != s.model)
      c.add("/control/problem", std::string(name(fc.problem)) + " control needs the " +
                                    name(model_of(fc.problem)) + " model");
    c.control_values("/control/values", fc.values, N, control_range(fc.problem, INFINITY));
  }
  return c.errors;
}

template <class Spec>
Grid checked_grid(const Spec& spec) {
  Grid grid;
  if (auto errors = check(spec, grid); !errors.empty()) throw InvalidSpec(std::move(errors));
  return grid;
}

}  // namespace

std::string values_length_message(long intervals, std::size_t given) {
  return "must hold exactly one value per grid interval: " + std::to_string(intervals) +
         " values, got " + std::to_string(given);
}

InvalidSpec::InvalidSpec(std::vector<FieldError> errors)
    : std::invalid_argument(summary(errors)), errors_(std::move(errors)) {}

std::vector<FieldError> validate(const Game& g, const std::string& pointer) {
  Checker c;
  check_game(c, g, pointer, true);
  return c.errors;
}

std::vector<FieldError> validate(const ProblemSpec& s) {
  Grid unused;
  return check(s, unused);
}
std::vector<FieldError> validate(const SimulationSpec& s) {
  Grid unused;
  return check(s, unused);
}
Grid validated_grid(const ProblemSpec& s) { return checked_grid(s); }
Grid validated_grid(const SimulationSpec& s) { return checked_grid(s); }

std::vector<std::string> warnings(const Game& g) {
  std::vector<std::string> w;
  if (!(g.A1.R < g.A1.T && g.A1.S < g.A1.P))
    w.push_back(
        "A1 does not make defection dominant (the paper assumes R1 < T1 and S1 < P1); "
        "the regime labels of SPEC section 4 may not apply");
  return w;
}

}  // namespace otoc
