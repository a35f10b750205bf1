// Typed errors. Services and controllers throw these; the app's single
// exception handler turns them into application/problem+json (RFC 9457).
#pragma once

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace otoc::server {

class HttpError : public std::runtime_error {
 public:
  HttpError(int status, std::string slug, std::string title, const std::string& detail)
      : std::runtime_error(detail),
        status_(status),
        slug_(std::move(slug)),
        title_(std::move(title)) {}

  int status() const { return status_; }
  const std::string& slug() const { return slug_; }  // "not-found": the problem type
  const std::string& title() const { return title_; }
  // Extra members of the problem body, and extra response headers.
  nlohmann::json extra = nlohmann::json::object();
  std::vector<std::pair<std::string, std::string>> headers;

 private:
  int status_;
  std::string slug_, title_;
};

inline HttpError bad_request(const std::string& detail) {
  return {400, "bad-request", "Bad Request", detail};
}
inline HttpError unauthorized(const std::string& detail) {
  HttpError e{401, "unauthorized", "Unauthorized", detail};
  e.headers.emplace_back("WWW-Authenticate", "Bearer");
  return e;
}
inline HttpError not_found(const std::string& detail) {
  return {404, "not-found", "Not Found", detail};
}
inline HttpError method_not_allowed(const std::string& detail, const std::string& allow) {
  HttpError e{405, "method-not-allowed", "Method Not Allowed", detail};
  e.headers.emplace_back("Allow", allow);
  return e;
}
inline HttpError conflict(const std::string& detail) {
  return {409, "conflict", "Conflict", detail};
}
inline HttpError unsupported_media_type(const std::string& detail) {
  return {415, "unsupported-media-type", "Unsupported Media Type", detail};
}
inline HttpError unprocessable(const std::string& detail) {
  return {422, "unprocessable", "Unprocessable Entity", detail};  // httplib's status line
}
inline HttpError unavailable(const std::string& slug, const std::string& detail,
                             int retry_after_s) {
  HttpError e{503, slug, "Service Unavailable", detail};
  e.headers.emplace_back("Retry-After", std::to_string(retry_after_s));
  return e;
}

}  // namespace otoc::server
