#include "job_query.hpp"

#include <algorithm>
#include <cctype>

namespace otoc::server {

using nlohmann::json;

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

const json* at(const json& facts, const json::json_pointer& p) {
  return facts.contains(p) ? &facts[p] : nullptr;
}

std::optional<double> number_at(const json& facts, const json::json_pointer& p) {
  const json* v = at(facts, p);
  if (!v || !v->is_number()) return std::nullopt;
  return v->get<double>();
}

// What a search's text is looked for in, in lower case: the verdict as the
// dashboard writes it too ("not converged").
std::string haystack(const JobRecord& r, const json& facts) {
  std::string out = r.annotation.name + '\n' + r.annotation.notes + '\n';
  for (const auto& t : r.annotation.tags) out += t + '\n';
  json request = json::parse(r.request, nullptr, false);
  if (request.is_object() && request.contains("preset") && request["preset"].is_string())
    out += request["preset"].get<std::string>() + '\n';
  out += std::string(name(r.problem)) + '\n' + name(r.status) + '\n';
  if (const json* m = at(facts, json::json_pointer("/solver/method")); m && m->is_string())
    out += m->get<std::string>() + '\n';
  if (r.summary) {
    std::string v = name(r.summary->solve.convergence);
    out += v + '\n';
    std::replace(v.begin(), v.end(), '_', ' ');
    out += v + '\n';
  }
  return lower(out);
}

}  // namespace

json job_facts(const JobRecord& r) {
  json facts = json::parse(r.spec, nullptr, false);
  if (!facts.is_object()) facts = json::object();
  if (r.summary) facts["summary"] = to_json(*r.summary);
  return facts;
}

bool matches(const JobQuery& q, const JobRecord& r, const json& facts) {
  if (!q.statuses.empty() && !q.statuses.count(r.status)) return false;
  if (!q.problems.empty() && !q.problems.count(r.problem)) return false;
  if (!q.methods.empty()) {
    const json* m = at(facts, json::json_pointer("/solver/method"));
    auto method = m && m->is_string() ? parse_solver_method(m->get<std::string>()) : std::nullopt;
    if (!method || !q.methods.count(*method)) return false;
  }
  if (!q.verdicts.empty() && !(r.summary && q.verdicts.count(r.summary->solve.convergence)))
    return false;
  for (const auto& t : q.tags)
    if (std::find(r.annotation.tags.begin(), r.annotation.tags.end(), t) == r.annotation.tags.end())
      return false;
  for (const auto& range : q.ranges) {
    auto v = number_at(facts, range.pointer.at);
    if (!v || (range.lo && *v < *range.lo) || (range.hi && *v > *range.hi)) return false;
  }
  if (!q.text.empty() && haystack(r, facts).find(q.text) == std::string::npos) return false;
  return true;
}

std::optional<double> sort_key(const JobQuery& q, const json& facts) {
  return q.sort ? number_at(facts, q.sort->at) : std::nullopt;
}

bool before(const Ranked& a, const Ranked& b, bool ascending) {
  if (a.key.has_value() != b.key.has_value()) return a.key.has_value();
  if (a.key && *a.key != *b.key) return ascending ? *a.key < *b.key : *a.key > *b.key;
  return a.id > b.id;
}

SortedPage::SortedPage(bool ascending, std::size_t limit, std::optional<Ranked> after)
    : ascending_(ascending), keep_(limit + 1), after_(std::move(after)) {}

void SortedPage::offer(Ranked r) {
  if (after_ && !before(*after_, r, ascending_)) return;
  best_.push_back(std::move(r));
  if (best_.size() >= 2 * keep_) trim();
}

// The first keep_ in order; the rest can never be on the page.
void SortedPage::trim() {
  const auto order = [&](const Ranked& a, const Ranked& b) { return before(a, b, ascending_); };
  if (best_.size() > keep_) {
    std::nth_element(best_.begin(), best_.begin() + static_cast<std::ptrdiff_t>(keep_), best_.end(),
                     order);
    best_.resize(keep_);
  }
  std::sort(best_.begin(), best_.end(), order);
}

std::vector<Ranked> SortedPage::take() {
  trim();
  return std::move(best_);
}

}  // namespace otoc::server
