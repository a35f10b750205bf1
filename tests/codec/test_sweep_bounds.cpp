// A sweep document's size is checked on its counts before any axis is
// expanded, and parse_sweep adds up the cost of its points. Each hostile
// document is parsed in a child process whose peak resident memory is
// compared with what the parent had: expansion first would cost gigabytes.
#include <doctest/doctest.h>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "otoc/codec/sweep.hpp"
#include "otoc/cost.hpp"

using namespace otoc;
using nlohmann::json;

namespace {

double resident_bytes() {
  std::ifstream in("/proc/self/statm");
  long pages = 0, resident = 0;
  in >> pages >> resident;
  return static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE));
}

// parse_sweep(doc) in a child: its exit code (0: refused naming `pointer`;
// 1: accepted; 2: refused elsewhere; -1: died) and the memory it took.
struct Parsed {
  int code = -1;
  double grew_bytes = 0;
};
Parsed parse_in_child(const json& doc, const std::string& pointer) {
  std::fflush(nullptr);
  const double before = resident_bytes();
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    int code = 1;
    try {
      codec::parse_sweep(doc);
    } catch (const InvalidSpec& e) {
      code = 2;
      for (const auto& f : e.errors())
        if (f.pointer == pointer) code = 0;
    } catch (...) {
      code = 3;
    }
    _exit(code);
  }
  int status = 0;
  rusage usage{};
  REQUIRE(wait4(pid, &status, 0, &usage) == pid);
  Parsed p;
  if (WIFEXITED(status)) p.code = WEXITSTATUS(status);
  p.grew_bytes = static_cast<double>(usage.ru_maxrss) * 1024 - before;
  return p;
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
