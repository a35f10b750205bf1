#include "sqlite_schema.hpp"

#include <string>
#include <tuple>
#include <vector>

#include <spdlog/spdlog.h>

#include "job.hpp"
#include "otoc/codec/codec.hpp"
#include "sqlite_util.hpp"

namespace otoc::server::sqlite {

namespace {

using nlohmann::json;

// The part of a stored result document that summarising needs, read back
// into the core's type. Only for upgrading stored jobs: a running service
// summarises the SolveResult it has.
SolveResult solution_in(const json& doc) {
  SolveResult r;
  r.J = doc.at("J").get<double>();
  r.theta = doc.at("theta").get<double>();
  if (doc.contains("gradient_norm")) r.gradient_norm = doc.at("gradient_norm").get<double>();
  auto status = parse_solve_status(doc.at("status").get<std::string>());
  if (!status) throw std::invalid_argument("unknown status " + doc.at("status").dump());
  r.status = *status;
  auto coordinates = parse_coordinates(doc.value("coordinates", "plain"));  // plain before auto
  if (!coordinates) throw std::invalid_argument("unknown coordinates");
  r.coordinates = *coordinates;
  r.breakdown = doc.value("breakdown", "");
  for (const auto& it : doc.at("history"))
    r.history.push_back({it.at("k").get<int>(), it.at("J").get<double>(),
                         it.at("theta").get<double>(), std::nullopt, 0});
  if (r.history.empty()) throw std::invalid_argument("the history is empty");
  const json& tr = doc.at("trajectory");
  r.trajectory.x = tr.at("x").get<std::vector<double>>();
  r.trajectory.n = tr.at("n").get<std::vector<double>>();
  if (tr.contains("o")) r.trajectory.o = tr.at("o").get<std::vector<double>>();
  r.u = tr.at("u").get<std::vector<double>>();
  r.stats.solve_ms = doc.at("stats").at("solve_ms").get<double>();
  r.warnings = doc.at("warnings").get<std::vector<std::string>>();
  return r;
}

// Version 1 summaries held a few numbers; a summary is now the core's
// summary of the solve and what a job adds. Each is rebuilt from its job's
// stored spec and result by the code that summarises a new job, so it comes
// out in the newest form: a later migration of summaries must accept one
// that already has its change (or rebuild them the same way).
void rebuild_summaries(sqlite3* db) {
  std::vector<std::tuple<std::string, std::string, std::string>> rows;
  {
    Stmt q(db,
           "SELECT id, spec, result FROM jobs WHERE summary IS NOT NULL AND result IS NOT NULL");
    while (q.step()) rows.emplace_back(q.col_text(0), q.col_text(1), q.col_text(2));
  }
  for (const auto& [id, spec, result] : rows) {
    std::string summary;
    try {
      const ProblemSpec parsed = codec::parse_problem(json::parse(spec));
      const json doc = json::parse(result);
      SolveResult solution = solution_in(doc);
      // The first release did not always write gradient_norm: where it did
      // not, the summary says null, and the verdict does not rest on it.
      const bool known = doc.contains("gradient_norm");
      solution.convergence = judge_stored(parsed.solver, solution, known).verdict;
      JobSummary s = JobSummary::of(parsed, solution);
      s.gradient_norm_known = known;
      summary = to_json(s).dump();
    } catch (const std::exception& e) {
      // Its result stays readable; only the quick look is lost.
      spdlog::warn("store: job {}: its summary cannot be rebuilt ({}); dropped", id, e.what());
    }
    Stmt(db, "UPDATE jobs SET summary = ? WHERE id = ?").text(summary, true).text(id).step();
  }
}

}  // namespace

int schema_version() { return migrations().back().version; }

int user_version(sqlite3* db) {
  Stmt q(db, "PRAGMA user_version");
  q.step();
  return static_cast<int>(q.col_int(0));
}

void migrate(sqlite3* db, const std::filesystem::path& file) {
  const int found = user_version(db);
  if (found > schema_version())
    throw StoreError(file.string() + " has schema version " + std::to_string(found) +
                     ", newer than this otoc-server knows (" + std::to_string(schema_version()) +
                     "): it was written by a newer otoc-server. Run that version on it, or use "
                     "another --data-dir.");
  const bool fresh = [&] {
    Stmt tables(db, "SELECT count(*) FROM sqlite_master WHERE type = 'table'");
    tables.step();
    return tables.col_int(0) == 0;
  }();
  for (const SqlMigration& m : migrations()) {
    if (m.version <= found) continue;
    try {
      exec(db, "BEGIN IMMEDIATE");
      exec(db, m.sql);
      if (m.version == 2) rebuild_summaries(db);  // what SQL alone cannot do
      exec(db, ("PRAGMA user_version = " + std::to_string(m.version)).c_str());
      exec(db, "COMMIT");
    } catch (const std::exception& e) {
      sqlite3_exec(db, "ROLLBACK", nullptr, nullptr, nullptr);
      throw StoreError("cannot migrate " + file.string() + " to schema version " +
                       std::to_string(m.version) + " (" + m.about + "): " + e.what());
    }
    if (!fresh)
      spdlog::info("store: {} migrated to schema version {} ({})", file.string(), m.version,
                   m.about);
  }
}

}  // namespace otoc::server::sqlite
