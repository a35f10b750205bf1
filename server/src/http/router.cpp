#include "router.hpp"

#include "errors.hpp"

namespace otoc::server {

std::vector<std::string> split_path(const std::string& path) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < path.size()) {
    if (path[i] == '/') {
      ++i;
      continue;
    }
    auto j = path.find('/', i);
    if (j == std::string::npos) j = path.size();
    out.push_back(path.substr(i, j - i));
    i = j;
  }
  return out;
}

namespace {

bool segments_match(const Route& r, const std::vector<std::string>& segs,
                    std::vector<std::string>* params) {
  if (r.segments.size() != segs.size()) return false;
  std::vector<std::string> captured;
  for (std::size_t i = 0; i < segs.size(); ++i) {
    const auto& p = r.segments[i];
    if (!p.empty() && p.front() == '{')
      captured.push_back(segs[i]);
    else if (p != segs[i])
      return false;
  }
  if (params) *params = std::move(captured);
  return true;
}

}  // namespace

void Router::add(std::string method, std::string pattern, RouteHandler handler, bool public_route) {
  Route r{std::move(method), std::move(pattern), std::move(handler), public_route, {}};
  r.segments = split_path(r.pattern);
  routes_.push_back(std::move(r));
}

Router::Match Router::match(const std::string& method, const std::string& path) const {
  auto segs = split_path(path);
  // One path per route: /jobs/ or //jobs is not /jobs (a client that
  // builds URLs by hand learns it at once, not from a cache or a proxy).
  std::string canonical;
  for (const auto& s : segs) canonical += "/" + s;
  if (canonical != path)
    throw not_found("no route " + path + (segs.empty() ? "" : "; did you mean " + canonical + "?"));
  const std::string& m = method == "HEAD" ? std::string("GET") : method;
  bool path_known = false;
  for (const auto& r : routes_) {
    Match out;
    if (!segments_match(r, segs, &out.params)) continue;
    path_known = true;
    if (r.method == m) {
      out.route = &r;
      return out;
    }
  }
  if (path_known) throw method_not_allowed(method + " is not supported on " + path, allowed(path));
  throw not_found("no route " + path);
}

std::string Router::allowed(const std::string& path) const {
  auto segs = split_path(path);
  std::string out;
  for (const auto& r : routes_)
    if (segments_match(r, segs, nullptr) && out.find(r.method) == std::string::npos)
      out += (out.empty() ? "" : ", ") + r.method;
  return out;
}

}  // namespace otoc::server
