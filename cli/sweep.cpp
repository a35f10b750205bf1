// otoc sweep and otoc sweep-merge: a sweep's points solved locally, in index
// order, optionally one shard of them; and shard outputs joined again.
#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "commands.hpp"
#include "otoc/codec/sweep.hpp"
#include "otoc/solver.hpp"

namespace otoc::cli {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;

enum class TableFormat { jsonl, csv };

TableFormat parse_format(const std::string& text) {
  if (text == "jsonl" || text == "json") return TableFormat::jsonl;
  if (text == "csv") return TableFormat::csv;
  throw UsageError("--format: '" + text + "' is not jsonl or csv");
}

int parse_count(const std::string& flag, const std::string& text) {
  try {
    std::size_t used = 0;
    const int n = std::stoi(text, &used);
    if (used == text.size()) return n;
  } catch (const std::exception&) {
  }
  throw UsageError(flag + ": '" + text + "' is not an integer");
}

std::string format_row(const ordered_json& row, const std::vector<std::string>& columns,
                       TableFormat format) {
  if (format == TableFormat::jsonl)
    return row.dump(-1, ' ', false, json::error_handler_t::replace) + "\n";
  return codec::csv_row(row, columns);
}

}  // namespace

int cmd_sweep(const Args& args) {
  if (wants_help(args, R"(usage: otoc sweep FILE|- [--format jsonl|csv] [--threads N] [--shard I/N]

Solves every point of the sweep in FILE (- reads standard input):
  {"base": SPEC or {"preset": NAME, "overrides": {...}},
   "axes": [{"path": "/objective/C2", "logspace": [0.001, 1, 13]},
            {"path": "/game/theta", "linspace": [0.3, 0.9, 7]},
            {"path": "/game/A0/0", "values": [4, 5, 6]}],
   "mode": "grid" | "zip", "keep": "summary" | "full",
   "warm_start": "cold" | "continuation" | "both"}
grid takes the cartesian product with the first axis varying slowest; zip
takes the axes' values together. Point i is the same spec in otoc sweep and the
service, and gives the same numbers, bit for bit, as otoc solve on that spec.
Writes one row per point in index order: index, the axis values, status, J,
theta, gradient_norm, solver_status, convergence, iterations_done, solve_ms,
x_T, n_T, o_T, mean_abs_u, max_abs_u, switches, regime, warnings, error,
otoc_version, otoc_commit, spec_sha256 (keep = full adds the whole result to
each JSON line). warm_start continuation solves each chain (a run of the last
axis's values) in order, each point from its predecessor's solved control,
and adds forward_passes, backward_passes, gradient_passes before error; both
solves each point cold and continued, keeps the larger J, and adds start_won
and start_gap.
  --format F    jsonl (one JSON object per line, the default) or csv
  --threads N   solve N points at once (default: the hardware threads)
  --shard I/N   only the points with index % N == I (continuation: the chains
                with chain % N == I), e.g. a Slurm array task:
                --shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT
Join shard outputs with otoc sweep-merge.
)"))
    return 0;
  std::string file;
  TableFormat format = TableFormat::jsonl;
  int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::size_t shard = 0, shards = 1;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&]() -> const std::string& {
      if (i + 1 >= args.size()) throw UsageError(a + " needs a value");
      return args[++i];
    };
    if (a == "--format") {
      format = parse_format(value());
    } else if (a == "--threads") {
      threads = parse_count(a, value());
      if (threads < 1 || threads > 1024) throw UsageError("--threads must be in [1, 1024]");
    } else if (a == "--shard") {
      const std::string& s = value();
      const auto slash = s.find('/');
      if (slash == std::string::npos) throw UsageError("--shard takes I/N, e.g. 0/4");
      const int I = parse_count("--shard", s.substr(0, slash));
      const int N = parse_count("--shard", s.substr(slash + 1));
      if (N < 1 || I < 0 || I >= N) throw UsageError("--shard I/N needs 0 <= I < N");
      shard = static_cast<std::size_t>(I), shards = static_cast<std::size_t>(N);
    } else if (a.size() > 1 && a[0] == '-') {
      throw UsageError("unknown option '" + a + "'");
    } else if (!file.empty()) {
      throw UsageError("expected one FILE, got '" + file + "' and '" + a + "'");
    } else {
      file = a;
    }
  }
  if (file.empty()) throw UsageError("missing FILE (use - for standard input)");

  const codec::Sweep sweep = codec::parse_sweep(read_json(file));
  const auto columns = codec::point_columns(sweep);
  // The unit of work and of sharding is a chain (a point alone when cold):
  // the shard's chains, their points in index order.
  const std::size_t chain = sweep.chain_length();
  std::vector<std::size_t> indices;
  for (std::size_t c = shard; c < sweep.chains(); c += shards)
    for (std::size_t i = c * chain; i < (c + 1) * chain; ++i) indices.push_back(i);

  if (format == TableFormat::csv) std::cout << codec::csv_header(columns);
  // Workers take points in order; the main thread writes each row as soon as
  // every row before it is written, so the output is in index order.
  std::vector<std::optional<std::string>> rows(indices.size());
  std::mutex mu;
  std::condition_variable ready;
  std::atomic<std::size_t> next{0};
  auto work = [&] {
    for (std::size_t c; (c = next++) * chain < indices.size();) {
      std::optional<InitialGuess> start;  // a chain's head starts from the base's
      for (std::size_t k = c * chain; k < (c + 1) * chain; ++k) {
        codec::SolvedPoint solved = codec::solve_point(sweep, indices[k], {}, 0, {}, start);
        start = std::move(solved.next);
        if (solved.result) solved.row["result"] = std::move(*solved.result);
        std::string text = format_row(solved.row, columns, format);
        std::lock_guard lock(mu);
        rows[k] = std::move(text);
        ready.notify_one();
      }
    }
  };
  std::vector<std::thread> pool;
  const auto n_threads =
      std::min<std::size_t>(static_cast<std::size_t>(threads), indices.size() / chain);
  for (std::size_t t = 0; t < n_threads; ++t) pool.emplace_back(work);
  for (std::size_t k = 0; k < indices.size(); ++k) {
    std::string text;
    {
      std::unique_lock lock(mu);
      ready.wait(lock, [&] { return rows[k].has_value(); });
      text = std::move(*rows[k]);
      rows[k].reset();
    }
    std::cout << text;
    if (k % 64 == 63) std::cout.flush();
  }
  for (auto& t : pool) t.join();
  std::cout.flush();
  return 0;
}

int cmd_sweep_merge(const Args& args) {
  if (wants_help(args, R"(usage: otoc sweep-merge [--sweep FILE] FILES...

Joins the outputs of otoc sweep --shard (all JSON lines or all CSV, as written)
into one table in index order on standard output, in the same format. Fails
(exit 1) naming the index when a point appears twice, or when one is missing:
with --sweep, any of the sweep's points; without it, any index below the
largest one seen.
)"))
    return 0;
  std::optional<std::size_t> expected;
  std::vector<std::string> files;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--sweep") {
      if (i + 1 >= args.size()) throw UsageError("--sweep needs a FILE");
      expected = codec::parse_sweep(read_json(args[++i])).points();
    } else if (args[i].size() > 1 && args[i][0] == '-') {
      throw UsageError("unknown option '" + args[i] + "'");
    } else {
      files.push_back(args[i]);
    }
  }
  if (files.empty()) throw UsageError("missing FILES (the outputs of otoc sweep --shard)");

  std::optional<TableFormat> format;
  std::string header;
  std::map<std::size_t, std::pair<std::string, std::string>> rows;  // index -> (line, file)
  for (const auto& path : files) {
    std::ifstream in(path);
    if (!in) throw UsageError("cannot read '" + path + "'");
    std::string line;
    bool first = true;
    for (std::size_t number = 1; std::getline(in, line); ++number, first = false) {
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.empty()) continue;
      const TableFormat here = line[0] == '{' ? TableFormat::jsonl : TableFormat::csv;
      if (first && !format) format = here;
      if (here != *format)
        throw std::runtime_error(path + ":" + std::to_string(number) +
                                 ": mixes JSON lines and CSV");
      std::size_t index = 0;
      const std::string where = path + ":" + std::to_string(number);
      if (*format == TableFormat::csv) {
        if (first) {
          if (header.empty()) header = line;
          if (line != header)
            throw std::runtime_error(where + ": another CSV header than " + files[0]);
          continue;
        }
        try {
          std::size_t used = 0;
          index = std::stoul(line.substr(0, line.find(',')), &used);
        } catch (const std::exception&) {
          throw std::runtime_error(where + ": the first cell is not a point index");
        }
      } else {
        const json row = json::parse(line, nullptr, false);
        if (!row.is_object() || !row.contains("index") || !row["index"].is_number_unsigned())
          throw std::runtime_error(where + ": not a row of otoc sweep (no \"index\")");
        index = row["index"].get<std::size_t>();
      }
      if (auto it = rows.find(index); it != rows.end())
        throw std::runtime_error("point " + std::to_string(index) + " appears twice: in " +
                                 it->second.second + " and " + where);
      rows.emplace(index, std::make_pair(line, where));
    }
  }
  const std::size_t total = expected ? *expected : (rows.empty() ? 0 : rows.rbegin()->first + 1);
  if (expected && !rows.empty() && rows.rbegin()->first >= total)
    throw std::runtime_error("point " + std::to_string(rows.rbegin()->first) +
                             " is not in the sweep (" + std::to_string(total) + " points)");
  std::size_t i = 0;
  for (const auto& [index, row] : rows) {
    if (index != i) throw std::runtime_error("point " + std::to_string(i) + " is missing");
    ++i;
  }
  if (i < total) throw std::runtime_error("point " + std::to_string(i) + " is missing");
  const char* eol = format == TableFormat::csv ? "\r\n" : "\n";
  if (format == TableFormat::csv) std::cout << header << eol;
  for (const auto& [index, row] : rows) std::cout << row.first << eol;
  return 0;
}

}  // namespace otoc::cli
