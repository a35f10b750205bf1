// Where the API lives. The one spelling of its prefix: the app routes under
// it, links and Location headers are built from it (here, in the HTTP layer:
// the services' views carry no URL), and the OpenAPI document names it as
// its server URL.
#pragma once

#include <string>
#include <string_view>

namespace otoc::server {

inline constexpr std::string_view kApiPrefix = "/api/v1";

// "/api/v1" + rest, rest starting with '/'.
inline std::string api_path(std::string_view rest) {
  std::string out(kApiPrefix);
  out += rest;
  return out;
}

inline std::string job_path(std::string_view id) { return api_path("/jobs/") + std::string(id); }

}  // namespace otoc::server
