#include "otoc/codec/presets.hpp"

namespace otoc {
namespace {

using nlohmann::json;

Preset solve_preset(std::string name, std::string description, json spec, double J, double theta,
                    double seconds, double independent_J) {
  return {std::move(name), "solve", std::move(description), std::move(spec), J,
          theta,           seconds, independent_J};
}

Preset opinion_comparison(std::string name, const char* label, json A0) {
  return {std::move(name),
          "simulate",
          std::string("Figure 3, regime ") + label +
              ": uncontrolled opinion model; set \"model\": \"game\" (and drop initial.o) for the "
              "feedback-evolving game without opinion",
          {{"model", "opinion"},
           {"game", {{"A0", std::move(A0)}, {"A1", {3, 1, 6, 2}}, {"theta", 0.5}, {"gamma", 0.5}}},
           {"initial", {{"x", 0.5}, {"n", 0.3}, {"o", 0.3}}},
           {"horizon", 300},
           {"dt", 0.01}},
          std::nullopt,
          std::nullopt,
          std::nullopt,
          std::nullopt};
}

json incentive_fig2(int iterations, json guess) {
  return {{"problem", "incentive"},
          {"game", {{"A0", {4.5, 4, 3, 3}}, {"A1", {3, 1, 6, 2}}, {"theta", 0.7}}},
          {"initial", {{"x", 0.7}, {"n", 0.3}}},
          {"horizon", 100},
          {"objective", {{"C1", 1}, {"C2", 0}}},
          {"control", {{"u_max", 1}, {"target", "R0"}}},
          {"solver",
           {{"iterations", iterations},
            {"dt", 0.01},
            {"alpha", 0.5},
            {"beta", 0.5},
            {"coordinates", "plain"},
            {"initial_guess", std::move(guess)}}}};
}

json opinion_fig(const char* problem, json A0, json initial, double C2, int iterations) {
  return {{"problem", problem},
          {"game", {{"A0", std::move(A0)}, {"A1", {3, 1, 6, 2}}, {"theta", 0.5}, {"gamma", 0.5}}},
          {"initial", std::move(initial)},
          {"horizon", 50},
          {"objective", {{"C1", 1}, {"C2", C2}}},
          {"solver",
           {{"iterations", iterations},
            {"dt", 0.01},
            {"alpha", 0.5},
            {"beta", 0.5},
            {"coordinates", "plain"},
            {"initial_guess", {{"type", "zero"}}}}},
          {"after_horizon", 50}};
}

// Figure 2a's problem from three sign-feedback starts, x_c = 0.50, 0.56, 0.62 (SPEC section 7:
// thresholds in [0.5, 0.68] reach the best known optimum, 29.97134 with 10 switches, where u_0 = 0
// stops at 25.635).
Preset fig2_global() {
  // Only what differs from the incentive defaults (fig2a's problem otherwise).
  json starts = json::array();
  for (double x_c : {0.5, 0.56, 0.62})
    starts.push_back({{"type", "sign_feedback"}, {"threshold", x_c}});
  json spec = {{"problem", "incentive"},
               {"game", {{"A0", {4.5, 4, 3, 3}}, {"theta", 0.7}}},
               {"initial", {{"x", 0.7}, {"n", 0.3}}},
               {"solver", {{"coordinates", "plain"}, {"starts", std::move(starts)}}}};
  return {"fig2-global",   "solve",      "fig2a from sign-feedback starts",
          std::move(spec), std::nullopt, std::nullopt,
          std::nullopt,    29.97134};
}

std::vector<Preset> make_presets() {
  const json v2 = {4.5, 4, 3, 3}, otoc = {7, 4, 3, 3};
  const json start = {{"x", 0.5}, {"n", 0.3}, {"o", 0.3}};
  return {
      solve_preset("fig2a", "Figure 2a: incentive control in regime V2, u_0 = 0, 40 iterations",
                   incentive_fig2(40, {{"type", "zero"}}), 25.6359, -0.0033, 485, 25.6349),
      solve_preset(
          "fig2b", "Figure 2b: incentive control in regime V2, u_0 = sgn(x - x_c), 20 iterations",
          incentive_fig2(20, {{"type", "sign_feedback"}}), 29.9707, -1.95e-5, 103, 29.9685),
      solve_preset("fig4a", "Figure 4a: propaganda in regime V2, C2 = 1, 20 iterations",
                   opinion_fig("propaganda", v2, start, 1, 20), 8.629, -0.0048, 69.938, 8.6295),
      solve_preset("fig4b", "Figure 4b: propaganda in regime V2, cheap control C2 = 0.001",
                   opinion_fig("propaganda", v2, start, 0.001, 20), 22.22, -0.023, 257.197,
                   22.2288),
      solve_preset("fig5a", "Figure 5a: awareness in regime V2, C2 = 0.001, 80 iterations",
                   opinion_fig("awareness", v2, start, 0.001, 80), 6.894, -0.0001, 313.2, 6.8911),
      solve_preset("fig5b",
                   "Figure 5b: awareness in regime OTOC, C2 = 0.001, (x, n, o) = (.5, .8, .8)",
                   opinion_fig("awareness", otoc, {{"x", 0.5}, {"n", 0.8}, {"o", 0.8}}, 0.001, 20),
                   10.24, -3.271e-6, 51.87, 10.2475),
      fig2_global(),
      opinion_comparison("fig3-toc1", "TOC1", {5, 2, 3, 3}),
      opinion_comparison("fig3-v2", "V2", v2),
      opinion_comparison("fig3-otoc", "OTOC", otoc),
  };
}

}  // namespace

const std::vector<Preset>& presets() {
  static const std::vector<Preset> all = make_presets();
  return all;
}

const Preset* find_preset(const std::string& name) {
  for (const auto& p : presets())
    if (p.name == name) return &p;
  return nullptr;
}

}  // namespace otoc
