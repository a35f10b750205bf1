// otoc sweep and sweep-merge as a user runs them: shards that union to the
// whole sweep, a merge that refuses a missing or doubled point, CSV that says
// what the JSON lines say, and numbers bit-identical with otoc solve.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct Run {
  int status = -1;
  std::string out;
  std::string err;
};

// Runs `otoc ARGS` through the shell; returns its status, stdout and stderr.
Run otoc(const std::string& args) {
  char err_path[] = "/tmp/otoc-sweep-cli-err-XXXXXX";
  const int fd = ::mkstemp(err_path);
  REQUIRE(fd >= 0);
  ::close(fd);
  const std::string cmd = std::string(OTOC_BIN) + " " + args + " 2>" + err_path;
  FILE* p = ::popen(cmd.c_str(), "r");
  REQUIRE(p);
  Run r;
  char buf[65536];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) r.out.append(buf, n);
  const int raw = ::pclose(p);
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  std::ifstream in(err_path);
  r.err.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  ::unlink(err_path);
  return r;
}

struct TempDir {
  fs::path path = fs::temp_directory_path() / ("otoc-sweep-cli-" + std::to_string(::getpid()));
  TempDir() { fs::create_directories(path); }
  ~TempDir() { fs::remove_all(path); }
  std::string file(const std::string& name, const std::string& text) const {
    std::ofstream(path / name) << text;
    return (path / name).string();
  }
};

std::vector<json> json_lines(const std::string& text) {
  std::vector<json> rows;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) rows.push_back(json::parse(line));
  return rows;
}

const json kSweep = {
    {"base",
     {{"preset", "fig4a"}, {"overrides", {{"horizon", 10}, {"solver", {{"iterations", 3}}}}}}},
    {"axes",
     {{{"path", "/objective/C2"}, {"logspace", {0.1, 1, 3}}},
      {{"path", "/game/theta"}, {"linspace", {0.4, 0.8, 3}}}}}};

}  // namespace

TEST_CASE("cli sweep: three shards union to the whole sweep, in index order, once each") {
  TempDir dir;
  const std::string doc = dir.file("sweep.json", kSweep.dump());
  const Run whole = otoc("sweep " + doc + " --threads 2");
  REQUIRE(whole.status == 0);
  const auto rows = json_lines(whole.out);
  REQUIRE(rows.size() == 9);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    CHECK(rows[i]["index"] == i);
    CHECK(rows[i]["status"] == "succeeded");
  }

  std::string shards;
  for (int i = 0; i < 3; ++i) {
    const Run part = otoc("sweep " + doc + " --threads 1 --shard " + std::to_string(i) + "/3");
    REQUIRE(part.status == 0);
    for (const auto& row : json_lines(part.out)) CHECK(row["index"].get<int>() % 3 == i);
    shards += " " + dir.file("part" + std::to_string(i) + ".jsonl", part.out);
  }
  const Run merged = otoc("sweep-merge --sweep " + doc + shards);
  REQUIRE(merged.status == 0);
  const auto merged_rows = json_lines(merged.out);
  REQUIRE(merged_rows.size() == rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    json a = rows[i], b = merged_rows[i];
    a.erase("solve_ms"), b.erase("solve_ms");  // wall time, the only field that may differ
    CHECK(a == b);
  }

  // A missing shard, or one given twice, is refused, naming the point.
  const std::string part0 = (dir.path / "part0.jsonl").string();
  const std::string part1 = (dir.path / "part1.jsonl").string();
  const Run missing = otoc("sweep-merge --sweep " + doc + " " + part0 + " " + part1);
  CHECK(missing.status == 1);
  CHECK_MESSAGE(missing.err.find("point 2 is missing") != std::string::npos, missing.err);
  const Run gap = otoc("sweep-merge " + part0 + " " + part1);  // 2 is missing below index 7
  CHECK(gap.status == 1);
  CHECK_MESSAGE(gap.err.find("point 2 is missing") != std::string::npos, gap.err);
  const Run twice = otoc("sweep-merge" + shards + " " + part1);
  CHECK(twice.status == 1);
  CHECK_MESSAGE(twice.err.find("point 1 appears twice") != std::string::npos, twice.err);
}

TEST_CASE("cli sweep: a point's numbers are otoc solve's, bit for bit, and CSV agrees") {
  TempDir dir;
  const std::string doc = dir.file("sweep.json", kSweep.dump());
  const auto rows = json_lines(otoc("sweep " + doc).out);
  REQUIRE(rows.size() == 9);
  for (int index : {0, 5, 8}) {
    CAPTURE(index);
    // The point's spec by hand: the preset with the overrides and the two values set.
    json point = json::parse(otoc("preset fig4a").out);
    point["horizon"] = 10;
    point["solver"]["iterations"] = 3;
    point["objective"]["C2"] = rows[index]["/objective/C2"];
    point["game"]["theta"] = rows[index]["/game/theta"];
    const Run solved = otoc("solve " + dir.file("point.json", point.dump()));
    REQUIRE(solved.status == 0);
    const json r = json::parse(solved.out);
    CHECK(r["J"] == rows[index]["J"]);
    CHECK(r["theta"] == rows[index]["theta"]);
    CHECK(r["trajectory"]["x"].back() == rows[index]["x_T"]);
    CHECK(r["trajectory"]["o"].back() == rows[index]["o_T"]);
    CHECK(r["iterations_done"] == rows[index]["iterations_done"]);
  }

  const Run csv = otoc("sweep " + doc + " --format csv");
  REQUIRE(csv.status == 0);
  std::istringstream in(csv.out);
  std::string header;
  std::getline(in, header);
  CHECK(header.rfind("index,/objective/C2,/game/theta,status,J,theta,", 0) == 0);
  std::size_t n = 0;
  for (std::string line; std::getline(in, line); ++n) {
    std::vector<std::string> cells;
    std::stringstream cs(line.substr(0, line.find('\r')));
    for (std::string c; std::getline(cs, c, ',');) cells.push_back(c);
    REQUIRE(cells.size() >= 5);
    CHECK(std::stoul(cells[0]) == n);
    CHECK(std::strtod(cells[4].c_str(), nullptr) == rows[n]["J"].get<double>());
  }
  CHECK(n == rows.size());
}

TEST_CASE("cli sweep: bad documents exit 2, bad options exit 2") {
  TempDir dir;
  json bad = kSweep;
  bad["axes"][1]["linspace"] = {-0.4, 0.8, 3};
  CHECK(otoc("sweep " + dir.file("bad.json", bad.dump())).status == 2);
  CHECK(otoc("sweep " + dir.file("ok.json", kSweep.dump()) + " --shard 3/3").status == 2);
  CHECK(otoc("sweep " + dir.file("ok.json", kSweep.dump()) + " --format xml").status == 2);
}
