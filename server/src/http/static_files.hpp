// The dashboard's files (static/), served at /. Every path is resolved to
// its real location (symbolic links followed) and refused unless that lies
// inside the static directory; control characters in a path are a 400; the
// packaging files (package.json, lock files, node_modules but the files
// index.html loads, dot files) are not served.
#pragma once

#include <string>

#include <httplib.h>

namespace otoc::server {

class StaticFiles {
 public:
  explicit StaticFiles(const std::string& dir);  // a missing directory serves nothing
  bool available() const { return !root_.empty(); }

  // Answers a GET or HEAD of a path outside the API. Throws HttpError (400, 404).
  void serve(const httplib::Request&, httplib::Response&) const;

  // Whether a path relative to the static directory ("js/app.js") may be served.
  static bool servable(const std::string& relative);
  static std::string content_type(const std::string& relative);

 private:
  std::string root_;  // canonical, no trailing slash
};

}  // namespace otoc::server
