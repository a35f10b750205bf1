// A search of the stored jobs (GET /jobs's filters and order): what a job
// must be to match, and the order of the matches. A job is judged on its
// record only (its spec as solved, its summary, its annotation), the same
// on either engine.
#pragma once

#include <optional>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "job.hpp"

namespace otoc::server {

// A JSON pointer into a job's facts: its spec as solved, with its summary
// under /summary ("/game/theta", "/summary/J").
struct FactPointer {
  std::string text;
  nlohmann::json::json_pointer at;
};

struct JobQuery {
  std::set<JobStatus> statuses;  // each set below: empty = any
  std::set<ProblemKind> problems;
  std::set<SolverMethod> methods;
  std::set<Convergence> verdicts;  // a job without a summary has none
  std::vector<std::string> tags;   // every one of them
  std::string text;  // q: in its name, notes, tags, preset, problem, method or verdict
  struct Range {
    FactPointer pointer;
    std::optional<double> lo, hi;  // inclusive
  };
  std::vector<Range> ranges;        // a number at the pointer within each
  std::optional<FactPointer> sort;  // none: newest first (by id)
  bool ascending = false;

  // Beyond the status and the default order: every job is looked at.
  bool searches() const {
    return !problems.empty() || !methods.empty() || !verdicts.empty() || !tags.empty() ||
           !text.empty() || !ranges.empty() || sort;
  }
};

// A job's facts, parsed once per look: {spec..., "summary": ...}.
nlohmann::json job_facts(const JobRecord&);
bool matches(const JobQuery&, const JobRecord&, const nlohmann::json& facts);

// The sort key of a job: the number at the query's sort pointer, if any.
std::optional<double> sort_key(const JobQuery&, const nlohmann::json& facts);

// A match's place in a sorted listing: the jobs with a key before those
// without, by the key (then newest first among equal keys).
struct Ranked {
  std::optional<double> key;
  std::string id;
};
bool before(const Ranked& a, const Ranked& b, bool ascending);

// A sorted search's page: of the matches offered (every stored job's), the
// first `limit + 1` after `after`, in order. It holds their keys and ids
// only, at most twice that many at once, so a search over any number of
// stored jobs keeps a page's worth; the page's status bodies are read after.
class SortedPage {
 public:
  SortedPage(bool ascending, std::size_t limit, std::optional<Ranked> after);
  void offer(Ranked);
  std::vector<Ranked> take();  // in order; more than `limit`: there is a next page
  std::size_t held() const { return best_.size(); }

 private:
  void trim();
  bool ascending_;
  std::size_t keep_;
  std::optional<Ranked> after_;
  std::vector<Ranked> best_;
};

}  // namespace otoc::server
