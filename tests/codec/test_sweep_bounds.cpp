// A sweep document's size is checked on its counts before any axis is
// expanded, and parse_sweep adds up the cost of its points. Each hostile
// document is parsed in a child process whose peak resident memory is
// compared with what the parent had: expansion first would cost gigabytes.
#include <doctest/doctest.h>

#include <unistd.h>

#include <string>

#include "child_memory.hpp"
#include "otoc/codec/sweep.hpp"
#include "otoc/cost.hpp"

using namespace otoc;
using nlohmann::json;

namespace {

// parse_sweep(doc) in a child: its exit code (0: refused naming `pointer`;
// 1: accepted; 2: refused elsewhere; 3: threw something else; -1: died) and
// the memory it took.
struct Parsed {
  int code = -1;
  double grew_bytes = 0;
};
Parsed parse_in_child(const json& doc, const std::string& pointer) {
  const test::ChildRun run = test::in_child([&] {
    try {
      codec::parse_sweep(doc);
    } catch (const InvalidSpec& e) {
      for (const auto& f : e.errors())
        if (f.pointer == pointer) return 0;
      return 2;
    } catch (...) {
      return 3;
    }
    return 1;
  });
  return {run.exit_code, run.peak_bytes};
}

json bounds_base() {
  return {{"preset", "fig4a"}, {"overrides", {{"solver", {{"iterations", 1}}}}}};
}

}  // namespace

TEST_CASE("1,200 axes of linspace [0.1, 1, 100000] are refused before one is expanded") {
  json axes = json::array();
  for (int a = 0; a < 1200; ++a)
    axes.push_back({{"path", "/game/theta"}, {"linspace", {0.1, 1, 100000}}});
  const json doc = {{"base", bounds_base()}, {"axes", axes}};
  const Parsed p = parse_in_child(doc, "/axes");
  CHECK(p.code == 0);
  MESSAGE("grew " << p.grew_bytes / 1e6 << " MB");
  CHECK(p.grew_bytes < 16e6);  // expanded first, the axes alone are 1.9 GB
}

TEST_CASE("a grid of legal axes whose product is too large is refused before expansion") {
  json axes = json::array();
  for (const char* path : {"/game/theta", "/objective/C2", "/initial/x"})
    axes.push_back({{"path", path}, {"linspace", {0.1, 0.9, 100000}}});
  const Parsed p = parse_in_child({{"base", bounds_base()}, {"axes", axes}}, "/axes");
  CHECK(p.code == 0);
  CHECK(p.grew_bytes < 16e6);
}

TEST_CASE("zip: more values in all than the bound, each axis legal, is refused at /axes") {
  json axes = json::array();
  for (const char* path :
       {"/game/theta", "/objective/C2", "/initial/x", "/initial/n", "/objective/C1", "/game/A0/0",
        "/game/A0/1", "/game/A0/2", "/game/A0/3", "/game/gamma", "/horizon"})
    axes.push_back({{"path", path}, {"linspace", {0.2, 0.8, 100000}}});
  const json doc = {{"base", bounds_base()}, {"axes", axes}, {"mode", "zip"}};
  const Parsed p = parse_in_child(doc, "/axes");
  CHECK(p.code == 0);
  CHECK(p.grew_bytes < 16e6);
  try {
    codec::parse_sweep(doc);
    FAIL("accepted");
  } catch (const InvalidSpec& e) {
    CHECK(std::string(e.errors().at(0).message).find("1100000 values in all; at most 1000000") !=
          std::string::npos);
  }
}

TEST_CASE("parse_sweep adds up the points' cost from the core's estimate") {
  const json doc = {{"base", bounds_base()},
                    {"axes",
                     {{{"path", "/solver/iterations"}, {"values", {1, 4}}},
                      {{"path", "/game/theta"}, {"linspace", {0.3, 0.9, 3}}}}},
                    {"keep", "full"}};
  const codec::Sweep s = codec::parse_sweep(doc);
  double work = 0, kept = 0;
  for (std::size_t i = 0; i < s.points(); ++i) {
    const SolveCost c = estimate_cost(codec::parse_problem(s.point_spec(i)));
    work += c.work;
    kept += c.result_values * codec::kResultBytesPerValue;
  }
  CHECK(s.cost.work == doctest::Approx(work));
  CHECK(s.cost.work == doctest::Approx(5000.0 * (3 * 2 + 3 * 5)));  // N = 5000
  CHECK(s.cost.point_work == doctest::Approx(5000.0 * 5));
  CHECK(s.cost.longest == 3);  // iterations 4, the first theta
  CHECK(s.cost.keep_bytes == doctest::Approx(kept));
  // The bound is real: every point's document written out is within it.
  for (std::size_t i = 0; i < s.points(); ++i) {
    const auto solved = codec::solve_point(s, i);
    REQUIRE(solved.result);
    CHECK(static_cast<double>(solved.result->dump().size()) <= s.cost.point_keep_bytes);
  }
  json summary = doc;
  summary["keep"] = "summary";
  CHECK(codec::parse_sweep(summary).cost.keep_bytes == 0);
}

TEST_CASE("the documented 100,000-point sweep is still accepted") {
  const json doc = {{"base", bounds_base()},
                    {"axes",
                     {{{"path", "/objective/C2"}, {"logspace", {0.001, 1, 400}}},
                      {{"path", "/game/theta"}, {"linspace", {0.3, 0.9, 250}}}}}};
  const codec::Sweep s = codec::parse_sweep(doc);
  CHECK(s.points() == 100000);
  CHECK(s.cost.work == doctest::Approx(1e5 * 5000 * 2));
}
