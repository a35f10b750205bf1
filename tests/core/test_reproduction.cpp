// The paper's numbers (SPEC §6) and the independent implementation's
// iteration paths (shared/reference/presets.json, copied to tests/core/data).
#include <doctest/doctest.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

#include "helpers.hpp"

using namespace otoc;
using nlohmann::json;

namespace {
const json& reference() {
  static const json ref = json::parse(std::ifstream(OTOC_REFERENCE_JSON))["presets"];
  return ref;
}
}  // namespace

TEST_CASE("each paper preset lands within 0.5% of its published J") {
  for (const auto& name : test::solve_preset_names()) {
    CAPTURE(name);
    const Preset& p = *find_preset(name);
    const SolveResult r = solve(test::preset_spec(name));
    CHECK(r.J == doctest::Approx(*p.published_J).epsilon(0.005));
    CHECK(std::isfinite(r.theta));
    CHECK(r.theta <= 0);
  }
}

TEST_CASE("iteration paths match the independent implementation") {
  // Same discretisation, so J and Theta agree to rounding at every k. fig5b
  // converges to the last digit by k = 11, where this solver stops with
  // line_search_stalled (SPEC §3) and the reference keeps taking steps that
  // change J in the 15th digit.
  for (const auto& name : test::solve_preset_names()) {
    CAPTURE(name);
    const json& ref = reference().at(name);
    const SolveResult r = solve(test::preset_spec(name));
    const auto &J = ref["J_history"], &theta = ref["theta_history"];
    if (name == "fig5b") {
      CHECK(r.status == SolveStatus::line_search_stalled);
      CHECK(r.J == doctest::Approx(ref["J"].get<double>()).epsilon(1e-12));
    } else {
      CHECK(r.history.size() == J.size());
    }
    for (std::size_t k = 0; k < r.history.size(); ++k) {
      CAPTURE(k);
      CHECK(r.history[k].J == doctest::Approx(J[k].get<double>()).epsilon(1e-10));
      CHECK(r.history[k].theta ==
            doctest::Approx(theta[k].get<double>()).epsilon(1e-7).scale(1e-9));
    }
  }
}

TEST_CASE("the cheap-control presets finish with finite numbers") {
  for (const char* name : {"fig4b", "fig5a", "fig5b"}) {
    CAPTURE(name);
    const SolveResult r = solve(test::preset_spec(name));
    CHECK(std::isfinite(r.J));
    CHECK(test::all_finite(r.u));
    CHECK(test::all_finite(r.lambda_o));
    for (const auto& h : r.history) CHECK((std::isfinite(h.J) && std::isfinite(h.theta)));
  }
}

TEST_CASE("uncontrolled OTOC keeps cycling over [0, 300]") {
  // Plain RK4 sticks at exactly (1, 1) near t = 200 (SPEC §3); the logit
  // simulation must keep oscillating with every state inside (0, 1).
  for (const char* model : {"game", "opinion"}) {
    CAPTURE(model);
    json spec = find_preset("fig3-otoc")->spec;
    spec["model"] = model;
    if (std::string(model) == "game") spec["initial"].erase("o");
    const SimulationResult r = simulate(codec::parse_simulation(spec));
    const auto& n = r.trajectory.n;
    const auto& x = r.trajectory.x;
    REQUIRE(n.size() == 30001);
    for (std::size_t i = 0; i < n.size(); ++i)
      REQUIRE((n[i] > 0 && n[i] < 1 && x[i] > 0 && x[i] < 1));
    int peaks_late = 0;
    double lo = 1, hi = 0;
    for (std::size_t i = 20000; i + 1 < n.size(); ++i) {
      if (n[i] > n[i - 1] && n[i] >= n[i + 1]) ++peaks_late;
      lo = std::min(lo, n[i]), hi = std::max(hi, n[i]);
    }
    // The game model turns at t = 209.7 and 270.3; with opinion the period
    // grows faster (turns at 10, 57, 157), so there only the sweep is checked.
    if (std::string(model) == "game") CHECK(peaks_late >= 2);
    CHECK(hi - lo > 0.9);  // and still sweeping the whole range
    CHECK(r.regime.label == "OTOC");
  }
}

// The objective's defaults (reward n^2, no discount, no terminal term) and
// no floor are the paper's problem: every solve preset comes out as the
// binary of 490144a solved it, to the bit (tests/core/data/presets_490144a.json).
TEST_CASE("the objective's defaults solve every preset bit for bit as 490144a") {
  std::string path = OTOC_REFERENCE_JSON;  // beside the independent implementation's
  path.replace(path.rfind("presets.json"), 12, "presets_490144a.json");
  const json ref = json::parse(std::ifstream(path))["presets"];
  REQUIRE(ref.size() == 7);
  auto fnv1a = [](std::uint64_t h, const std::vector<double>& v) {
    for (double d : v) {
      unsigned char b[sizeof d];
      std::memcpy(b, &d, sizeof d);
      for (unsigned char c : b) h = (h ^ c) * 0x100000001b3ULL;
    }
    return h;
  };
  for (const auto& [name, want] : ref.items()) {
    CAPTURE(name);
    const ProblemSpec spec = test::preset_spec(name);
    REQUIRE_FALSE(spec.constraints);
    const SolveResult r = solve(spec);
    CHECK(r.J == want["J"].get<double>());
    CHECK(r.theta == want["theta"].get<double>());
    REQUIRE(r.history.size() == want["J_history"].size());
    for (std::size_t k = 0; k < r.history.size(); ++k)
      CHECK(r.history[k].J == want["J_history"][k].get<double>());
    char hash[17];
    std::snprintf(hash, sizeof hash, "%016llx",
                  static_cast<unsigned long long>(
                      fnv1a(fnv1a(0xcbf29ce484222325ULL, r.trajectory.x), r.trajectory.n)));
    CHECK(std::string(hash) == want["xn_fnv1a"].get<std::string>());
  }
}
