// A small router for the API (paths under kApiPrefix): path segments matched
// literally or captured ("{id}"), so an unknown path is a 404 and a known path
// with the wrong method a 405 with Allow, which httplib's regex routes cannot
// tell apart.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <httplib.h>

namespace otoc::server {

struct RequestContext {
  const httplib::Request& req;
  httplib::Response& res;
  std::vector<std::string> params;  // captured segments, in order
  const std::string& param(std::size_t i) const { return params.at(i); }
};

using RouteHandler = std::function<void(RequestContext&)>;

struct Route {
  std::string method;   // GET, POST, DELETE
  std::string pattern;  // "/jobs/{id}/result", relative to the API prefix
  RouteHandler handler;
  bool public_route = false;  // reachable without the API token
  std::vector<std::string> segments;
};

class Router {
 public:
  void add(std::string method, std::string pattern, RouteHandler handler,
           bool public_route = false);

  struct Match {
    const Route* route = nullptr;
    std::vector<std::string> params;
  };
  // Throws not_found (no such path) or method_not_allowed (path exists).
  // HEAD matches GET routes.
  Match match(const std::string& method, const std::string& path) const;
  // "GET, DELETE" for a path, empty when no route has it.
  std::string allowed(const std::string& path) const;

 private:
  std::vector<Route> routes_;
};

std::vector<std::string> split_path(const std::string& path);

}  // namespace otoc::server
