#include "static_files.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "errors.hpp"

namespace otoc::server {

namespace fs = std::filesystem;

namespace {

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

}  // namespace

StaticFiles::StaticFiles(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return;
  auto root = fs::canonical(dir, ec);
  if (!ec) root_ = root.string();
}

bool StaticFiles::servable(const std::string& rel) {
  // The page loads these two from node_modules (static/index.html).
  if (rel == "node_modules/uplot/dist/uPlot.min.css" ||
      rel == "node_modules/uplot/dist/uPlot.iife.min.js")
    return true;
  std::stringstream in(rel);
  bool first = true;
  for (std::string seg; std::getline(in, seg, '/'); first = false) {
    if (seg.empty() || seg.front() == '.') return false;  // dot files, "..", "//"
    if (first && seg == "node_modules") return false;
  }
  const std::string file = rel.substr(rel.rfind('/') + 1);
  return !(file == "package.json" || file == "package-lock.json" || file == "npm-shrinkwrap.json" ||
           file == "yarn.lock" || file == "pnpm-lock.yaml");
}

std::string StaticFiles::content_type(const std::string& rel) {
  static const std::pair<const char*, const char*> types[] = {
      {".html", "text/html; charset=utf-8"},
      {".js", "text/javascript; charset=utf-8"},
      {".mjs", "text/javascript; charset=utf-8"},
      {".css", "text/css; charset=utf-8"},
      {".json", "application/json"},
      {".map", "application/json"},
      {".svg", "image/svg+xml"},
      {".png", "image/png"},
      {".ico", "image/x-icon"},
      {".woff2", "font/woff2"},
      {".txt", "text/plain; charset=utf-8"},
  };
  for (const auto& [ext, type] : types)
    if (ends_with(rel, ext)) return type;
  return "application/octet-stream";
}

void StaticFiles::serve(const httplib::Request& req, httplib::Response& res) const {
  const std::string& path = req.path;  // percent-decoded by httplib
  for (unsigned char ch : path)
    if (ch < 0x20 || ch == 0x7f)
      throw bad_request("the path has a control character (byte " + std::to_string(ch) + ")");
  if (root_.empty()) throw not_found("nothing at " + path);
  std::string rel = path.substr(
      path.find_first_not_of('/') == std::string::npos ? path.size() : path.find_first_not_of('/'));
  if (rel.empty() || rel.back() == '/') rel += "index.html";
  if (!servable(rel)) throw not_found("nothing at " + path);
  // The real location, every link followed, must still be inside the root.
  std::error_code ec;
  const fs::path real = fs::canonical(fs::path(root_) / rel, ec);
  const std::string real_s = real.string();
  if (ec || real_s.size() <= root_.size() || real_s.compare(0, root_.size(), root_) != 0 ||
      real_s[root_.size()] != '/' || !servable(real_s.substr(root_.size() + 1)) ||
      !fs::is_regular_file(real, ec))
    throw not_found("nothing at " + path);
  std::ifstream in(real, std::ios::binary);
  if (!in) throw not_found("nothing at " + path);
  std::ostringstream body;
  body << in.rdbuf();
  res.status = 200;
  res.set_header("Cache-Control", "no-cache");
  res.set_content(body.str(), content_type(rel));
}

}  // namespace otoc::server
