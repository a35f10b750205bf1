#include "otoc/validate.hpp"

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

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

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr Bound kFinite{};
constexpr Bound kPositive{.min = 0, .exclusive_min = true};
constexpr Bound kNonNegative{.min = 0};
constexpr Bound kOpenUnit{.min = 0, .max = 1, .exclusive_min = true, .exclusive_max = true};
constexpr Bound integers(int lo, int hi, const char* note = nullptr) {
  return {.min = double(lo), .max = double(hi), .integer = true, .note = note};
}

// Which problems (or models) a bound applies to: a bit per enum value.
constexpr unsigned kEvery = ~0u;
constexpr unsigned bit(ProblemKind p) { return 1u << static_cast<int>(p); }
constexpr unsigned bit(ModelKind m) { return 1u << static_cast<int>(m); }
constexpr unsigned kOpinionProblems = bit(ProblemKind::propaganda) | bit(ProblemKind::awareness);

struct FieldBound {
  std::string_view pointer;
  Bound bound;
  unsigned applies = kEvery;
};

// Every bound of the models' fields (a game and an initial state), which
// problem and simulation specs share.
constexpr FieldBound kModelBounds[] = {
    {"/game/theta", kPositive},   {"/game/gamma", kPositive, bit(ModelKind::opinion)},
    {"/game/epsilon", kPositive}, {"/initial/x", kOpenUnit},
    {"/initial/n", kOpenUnit},    {"/initial/o", kOpenUnit, bit(ModelKind::opinion)},
};

// Every other bound of a problem spec, by field; payoffs are any finite numbers.
constexpr FieldBound kProblemBounds[] = {
    {"/horizon", kPositive},
    {"/objective/C1", kPositive},
    {"/objective/C2", kNonNegative, bit(ProblemKind::incentive)},
    {"/objective/C2", kPositive, kOpinionProblems},
    {"/objective/reward/p", kPositive},
    {"/objective/discount", kNonNegative},
    {"/objective/terminal", kFinite},
    {"/constraints/n_min", kOpenUnit},
    {"/constraints/x_min", kOpenUnit},
    {"/control/u_max", kPositive, bit(ProblemKind::incentive)},
    {"/solver/iterations", integers(0, kMaxIterations)},
    {"/solver/dt", kPositive},
    {"/solver/alpha", kOpenUnit},
    {"/solver/beta", kOpenUnit},
    {"/solver/theta_tolerance", kNonNegative},
    {"/solver/max_backtracks", integers(0, 1000)},
    {"/solver/initial_guess/threshold", kOpenUnit},
    {"/solver/initial_guess/multipliers", kNonNegative},
    {"/solver/initial_guess/penalty", {.min = 0, .max = 1e8, .exclusive_min = true}},
    {"/solver/threads", integers(0, kMaxThreads, "(0: one per hardware thread)")},
    {"/solver/lbfgsb/memory", integers(1, 100)},
    {"/solver/lbfgsb/gradient_tolerance", kNonNegative},
    {"/solver/lbfgsb/f_tolerance", kNonNegative},
    {"/solver/lbfgsb/max_evaluations", integers(1, kMaxEvaluations)},
    {"/after_horizon", kNonNegative},  // 0: no continuation
};

constexpr FieldBound kSimulationBounds[] = {
    {"/horizon", kPositive},
    {"/dt", kPositive},
};

template <std::size_t N>
const Bound* find_bound(const FieldBound (&table)[N], unsigned which, std::string_view pointer) {
  for (const FieldBound& f : table)
    if (f.pointer == pointer && (f.applies & which)) return &f.bound;
  return nullptr;
}

// A bound validate() checks must be in the table: looked up by the field's
// pointer, so that the table is the one statement of it.
const Bound& bound_of(ProblemKind kind, std::string_view pointer) {
  if (const Bound* b = field_bound(kind, pointer)) return *b;
  throw std::logic_error("validate: no bound for " + std::string(pointer));
}
const Bound& bound_of(ModelKind model, std::string_view pointer) {
  if (const Bound* b = field_bound(model, pointer)) return *b;
  throw std::logic_error("validate: no bound for " + std::string(pointer));
}

// Admissible control values of a problem (SPEC §2), with the words for a bad one.
struct ControlRange {
  Bound bound;
  std::string text;
  bool admits(double v) const { return bound.admits(v); }
};

// u_max = infinity for a simulation's fixed control, which no u_max bounds.
ControlRange control_range(ProblemKind kind, double u_max) {
  const Bound b = control_bound(kind, u_max);
  if (kind == ProblemKind::incentive && std::isfinite(u_max))
    return {b, "must be in [-u_max, u_max] = [" + num(b.min) + ", " + num(b.max) + "]"};
  return {b, b.message()};
}

// Collects errors as a spec is walked; each check names its field.
class Checker {
 public:
  std::vector<FieldError> errors;

  void add(std::string pointer, std::string message) {
    errors.push_back({std::move(pointer), std::move(message)});
  }
  void check(const std::string& ptr, double v, const Bound& b) {
    if (!b.admits(v)) add(ptr, b.message());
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
  // A horizon (within its bound) must be a multiple of dt with at most
  // kMaxGridPoints intervals.
  long grid(const std::string& ptr, double horizon, double dt, bool dt_ok) {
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
  for (int i = 0; i < 4; ++i) c.check(ptr + "/" + std::to_string(i), v[i], kFinite);
}

// A game's and an initial state's fields are bounded alike in problem and
// simulation specs, by the model: the simulation table says how.
void check_game(Checker& c, const Game& g, const std::string& ptr, ModelKind model) {
  check_payoffs(c, ptr + "/A0", g.A0);
  check_payoffs(c, ptr + "/A1", g.A1);
  c.check(ptr + "/theta", g.theta, bound_of(model, "/game/theta"));
  if (model == ModelKind::opinion) c.check(ptr + "/gamma", g.gamma, bound_of(model, "/game/gamma"));
  c.check(ptr + "/epsilon", g.epsilon, bound_of(model, "/game/epsilon"));
}

void check_initial(Checker& c, const InitialState& s, ModelKind model) {
  c.check("/initial/x", s.x, bound_of(model, "/initial/x"));
  c.check("/initial/n", s.n, bound_of(model, "/initial/n"));
  if (model == ModelKind::opinion) c.check("/initial/o", s.o, bound_of(model, "/initial/o"));
}

// The checks of a problem spec; fills `grid` as far as the spec allows.
std::vector<FieldError> check(const ProblemSpec& s, Grid& grid) {
  Checker c;
  const ProblemKind kind = s.problem;
  auto bound = [kind](std::string_view pointer) -> const Bound& { return bound_of(kind, pointer); };
  check_game(c, s.game, "/game", model_of(kind));
  check_initial(c, s.initial, model_of(kind));
  c.check("/objective/C1", s.C1, bound("/objective/C1"));
  c.check("/objective/C2", s.C2, bound("/objective/C2"));
  if (s.reward.kind == RewardKind::power)
    c.check("/objective/reward/p", s.reward.p, bound("/objective/reward/p"));
  c.check("/objective/discount", s.discount, bound("/objective/discount"));
  c.check("/objective/terminal", s.terminal, bound("/objective/terminal"));
  if (kind == ProblemKind::incentive) c.check("/control/u_max", s.u_max, bound("/control/u_max"));
  if (const auto& f = s.constraints) {
    if (!f->n_min_max) c.check("/constraints/n_min", f->n_min, bound("/constraints/n_min"));
    if (f->x_min) c.check("/constraints/x_min", *f->x_min, bound("/constraints/x_min"));
    // A floor is a state constraint, which Algorithm 1's pointwise maximisation of H cannot
    // honour; the augmented Lagrangian runs on lbfgsb's exact gradient.
    if (s.solver.method != SolverMethod::lbfgsb)
      c.add("/solver/method",
            "a floor (constraints) needs method \"lbfgsb\"; hill_climb cannot honour a state "
            "constraint");
  }

  const SolverOptions& o = s.solver;
  const bool dt_ok = bound("/solver/dt").admits(o.dt);
  c.check("/solver/dt", o.dt, bound("/solver/dt"));
  c.check("/horizon", s.horizon, bound("/horizon"));
  const long N =
      bound("/horizon").admits(s.horizon) ? c.grid("/horizon", s.horizon, o.dt, dt_ok) : -1;
  grid.dt = o.dt;
  grid.intervals = N;
  c.check("/after_horizon", s.after_horizon, bound("/after_horizon"));
  if (s.after_horizon > 0)
    grid.after_intervals = c.grid("/after_horizon", s.after_horizon, o.dt, dt_ok);
  c.check("/solver/iterations", o.iterations, bound("/solver/iterations"));
  c.check("/solver/alpha", o.alpha, bound("/solver/alpha"));
  c.check("/solver/beta", o.beta, bound("/solver/beta"));
  c.check("/solver/theta_tolerance", o.theta_tolerance, bound("/solver/theta_tolerance"));
  c.check("/solver/max_backtracks", o.max_backtracks, bound("/solver/max_backtracks"));

  const ControlRange range = control_range(kind, s.u_max);
  auto check_guess = [&](const InitialGuess& g, const std::string& gp) {
    if (!takes_guess(kind, g.kind))
      c.add(gp + "/type", std::string(name(g.kind)) + " is defined for the incentive problem only");
    switch (g.kind) {
      case GuessKind::zero:
      case GuessKind::sign_feedback: break;
      case GuessKind::constant:
        if (!range.admits(g.value)) c.add(gp + "/value", range.text);
        break;
      case GuessKind::values: c.control_values(gp + "/values", g.values, N, range); break;
    }
    if (g.threshold) {
      if (g.kind != GuessKind::sign_feedback)
        c.add(gp + "/threshold", "only the \"sign_feedback\" initial guess takes a threshold");
      else
        c.check(gp + "/threshold", *g.threshold, bound("/solver/initial_guess/threshold"));
    }
    if (!g.multipliers.empty()) {
      const std::string mp = gp + "/multipliers";
      if (g.kind != GuessKind::values)
        c.add(mp, "only the \"values\" initial guess takes multipliers");
      else if (!s.constraints)
        c.add(mp, "multipliers warm-start a floor: they need constraints");
      else if (N > 0 && static_cast<long>(g.multipliers.size()) != 2 * N + 1)
        c.add(mp, "needs one multiplier per state-grid point t = j dt/2, j = 0..2N: " +
                      std::to_string(2 * N + 1) + " values, got " +
                      std::to_string(g.multipliers.size()));
      else
        for (std::size_t j = 0; j < g.multipliers.size(); ++j)
          if (!bound("/solver/initial_guess/multipliers").admits(g.multipliers[j])) {
            c.add(mp + "/" + std::to_string(j),
                  bound("/solver/initial_guess/multipliers").message());
            break;
          }
    }
    if (g.penalty) {
      if (g.multipliers.empty())
        c.add(gp + "/penalty", "a penalty warm-starts the multipliers: it needs multipliers");
      else
        c.check(gp + "/penalty", *g.penalty, bound("/solver/initial_guess/penalty"));
    }
  };
  check_guess(o.initial_guess, "/solver/initial_guess");
  if (o.starts.size() > kMaxStarts)
    c.add("/solver/starts", "may hold at most " + std::to_string(kMaxStarts) + " initial guesses");
  else
    for (std::size_t i = 0; i < o.starts.size(); ++i)
      check_guess(o.starts[i], "/solver/starts/" + std::to_string(i));
  c.check("/solver/threads", o.threads, bound("/solver/threads"));

  const LbfgsbOptions& l = o.lbfgsb;
  c.check("/solver/lbfgsb/memory", l.memory, bound("/solver/lbfgsb/memory"));
  c.check("/solver/lbfgsb/gradient_tolerance", l.gradient_tolerance,
          bound("/solver/lbfgsb/gradient_tolerance"));
  c.check("/solver/lbfgsb/f_tolerance", l.f_tolerance, bound("/solver/lbfgsb/f_tolerance"));
  c.check("/solver/lbfgsb/max_evaluations", l.max_evaluations,
          bound("/solver/lbfgsb/max_evaluations"));
  return c.errors;
}

std::vector<FieldError> check(const SimulationSpec& s, Grid& grid) {
  Checker c;
  const ModelKind model = s.model;
  check_game(c, s.game, "/game", model);
  check_initial(c, s.initial, model);
  const Bound& dt = bound_of(model, "/dt");
  const Bound& horizon = bound_of(model, "/horizon");
  const bool dt_ok = dt.admits(s.dt);
  c.check("/dt", s.dt, dt);
  c.check("/horizon", s.horizon, horizon);
  const long N = horizon.admits(s.horizon) ? c.grid("/horizon", s.horizon, s.dt, dt_ok) : -1;
  grid.dt = s.dt;
  grid.intervals = N;
  if (s.control) {
    const FixedControl& fc = *s.control;
    if (model_of(fc.problem) != s.model)
      c.add("/control/problem", std::string(name(fc.problem)) + " control needs the " +
                                    name(model_of(fc.problem)) + " model");
    c.control_values("/control/values", fc.values, N, control_range(fc.problem, kInf));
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

bool Bound::admits(double v) const {
  if (!std::isfinite(v)) return false;
  if (exclusive_min ? !(v > min) : !(v >= min)) return false;
  if (exclusive_max ? !(v < max) : !(v <= max)) return false;
  return !integer || v == std::floor(v);
}

std::string Bound::message() const {
  std::string text;
  if (integer) {
    text = "must be an integer in [" + std::to_string(static_cast<long long>(min)) + ", " +
           std::to_string(static_cast<long long>(max)) + "]";
  } else if (std::isfinite(min) && std::isfinite(max)) {
    text = std::string("must be in the ") +
           (exclusive_min && exclusive_max ? "open interval " : "") + (exclusive_min ? "(" : "[") +
           num(min) + ", " + num(max) + (exclusive_max ? ")" : "]");
  } else if (std::isfinite(min)) {
    text = "must be a finite number " + std::string(exclusive_min ? "> " : ">= ") + num(min);
  } else if (std::isfinite(max)) {
    text = "must be a finite number " + std::string(exclusive_max ? "< " : "<= ") + num(max);
  } else {
    text = "must be a finite number";
  }
  return note ? text + " " + note : text;
}

const Bound* field_bound(ProblemKind kind, std::string_view pointer) {
  if (const Bound* b = find_bound(kProblemBounds, bit(kind), pointer)) return b;
  return find_bound(kModelBounds, bit(model_of(kind)), pointer);
}

const Bound* field_bound(ModelKind model, std::string_view pointer) {
  if (const Bound* b = find_bound(kSimulationBounds, bit(model), pointer)) return b;
  return find_bound(kModelBounds, bit(model), pointer);
}

Bound control_bound(ProblemKind kind, double u_max) {
  const detail::ControlBounds b = detail::control_bounds(kind, u_max);
  return {.min = b.lo, .max = b.hi};
}

bool takes_guess(ProblemKind kind, GuessKind guess) {
  return guess != GuessKind::sign_feedback || kind == ProblemKind::incentive;
}

std::string values_length_message(long intervals, std::size_t given) {
  return "must hold exactly one value per grid interval: " + std::to_string(intervals) +
         " values, got " + std::to_string(given);
}

InvalidSpec::InvalidSpec(std::vector<FieldError> errors)
    : std::invalid_argument(summary(errors)), errors_(std::move(errors)) {}

std::vector<FieldError> validate(const Game& g, const std::string& pointer) {
  Checker c;
  check_game(c, g, pointer, ModelKind::opinion);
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
