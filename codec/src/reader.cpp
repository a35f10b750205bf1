#include "reader.hpp"

#include <cmath>
#include <string>
#include <vector>

#include "otoc/codec/json_text.hpp"

namespace otoc::codec::detail {

std::string pointer_token(const std::string& key) {
  std::string out;
  for (char c : key) {
    if (c == '~')
      out += "~0";
    else if (c == '/')
      out += "~1";
    else
      out += c;
  }
  return out;
}

Reader::Reader(const json* j, std::string pointer, std::vector<FieldError>& errors)
    : j_(j), ptr_(std::move(pointer)), errors_(&errors) {
  if (j_ && !j_->is_object()) {
    error(ptr_.empty() ? "" : ptr_, "must be a JSON object");
    j_ = nullptr;
  }
}

void Reader::error(const std::string& pointer, std::string message) {
  errors_->push_back({pointer, std::move(message)});
}

const json* Reader::field(const char* key) {
  known_.insert(key);
  if (!j_) return nullptr;
  auto it = j_->find(key);
  return it == j_->end() ? nullptr : &*it;
}

Reader Reader::object(const char* key, bool required) {
  const json* v = field(key);
  if (!v && required && j_) error(child(key), "is required");
  return Reader(v, child(key), *errors_);
}

void Reader::number(const char* key, double& out, bool required) {
  const json* v = field(key);
  if (!v) {
    if (required && j_) error(child(key), "is required");
    return;
  }
  if (!v->is_number()) return error(child(key), "must be a number");
  out = v->get<double>();
}

void Reader::integer(const char* key, int& out) {
  const json* v = field(key);
  if (!v) return;
  if (!v->is_number()) return error(child(key), "must be an integer");
  const double d = v->get<double>();
  if (d != std::floor(d) || std::abs(d) > 2e9) return error(child(key), "must be an integer");
  out = static_cast<int>(d);
}

void Reader::payoffs(const char* key, Payoffs& out, bool required) {
  const json* v = field(key);
  if (!v) {
    if (required && j_) error(child(key), "is required");
    return;
  }
  if (!v->is_array() || v->size() != 4)
    return error(child(key), "must be an array of four numbers [R, S, T, P]");
  double p[4];
  for (std::size_t i = 0; i < 4; ++i) {
    if (!(*v)[i].is_number())
      return error(child(key) + "/" + std::to_string(i), "must be a number");
    p[i] = (*v)[i].get<double>();
  }
  out = {p[0], p[1], p[2], p[3]};
}

void Reader::numbers(const char* key, std::vector<double>& out, bool required) {
  const json* v = field(key);
  if (!v) {
    if (required && j_) error(child(key), "is required");
    return;
  }
  if (!v->is_array()) return error(child(key), "must be an array of numbers");
  out.clear();
  out.reserve(v->size());
  for (std::size_t i = 0; i < v->size(); ++i) {
    if (!(*v)[i].is_number())
      return error(child(key) + "/" + std::to_string(i), "must be a number");
    out.push_back((*v)[i].get<double>());
  }
}

int Reader::choice(const char* key, const std::vector<std::string>& names, bool required) {
  const json* v = field(key);
  std::string allowed;
  for (std::size_t i = 0; i < names.size(); ++i) allowed += (i ? ", \"" : "\"") + names[i] + "\"";
  if (!v) {
    if (required && j_) error(child(key), "is required: one of " + allowed);
    return -1;
  }
  if (v->is_string()) {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (v->get<std::string>() == names[i]) return static_cast<int>(i);
  }
  error(child(key), "must be one of " + allowed);
  return -1;
}

void Reader::forbid(const char* key, const std::string& why) {
  known_.insert(key);
  if (j_ && j_->contains(key)) error(child(key), why);
}

void Reader::finish() {
  if (!j_) return;
  for (const auto& [key, value] : j_->items())
    if (!known_.count(key)) error(child(key), "unknown field");
}

}  // namespace otoc::codec::detail

// ---------------------------------------------------------------- JSON text

namespace otoc::codec {

namespace {

using nlohmann::json;

// Builds the value as nlohmann's own DOM parser does, keeping the pointer
// of the place being read, so that every refusal can name it.
class StrictSax {
 public:
  explicit StrictSax(int max_depth) : max_depth_(max_depth) {}

  json root;
  std::string error;
  std::string error_pointer;
  std::size_t error_offset = 0;
  std::size_t position = 0;  // set by the caller after a failure

  // The place the next value goes to.
  std::string here() const {
    std::string out;
    for (const auto& f : stack_) {
      if (&f == &stack_.back()) break;
      out += "/" + f.token;
    }
    if (!stack_.empty()) {
      const Frame& top = stack_.back();
      out += "/" + (top.node->is_array() ? std::to_string(top.node->size()) : top.token);
    }
    return out;
  }

  bool null() { return put(nullptr); }
  bool boolean(bool b) { return put(b); }
  bool number_integer(json::number_integer_t v) { return put(v); }
  bool number_unsigned(json::number_unsigned_t v) { return put(v); }
  bool number_float(json::number_float_t v, const json::string_t&) {
    constexpr double kExact = 9007199254740992.0;  // 2^53
    if (std::isfinite(v) && v == std::floor(v) && std::abs(v) <= kExact &&
        !(v == 0 && std::signbit(v)))
      return put(static_cast<json::number_integer_t>(v));
    return put(v);
  }
  bool string(json::string_t& s) { return put(std::move(s)); }
  bool binary(json::binary_t&) { return fail(here(), "binary values are not JSON"); }

  bool start_object(std::size_t) { return open(json::object()); }
  bool start_array(std::size_t) { return open(json::array()); }
  bool end_object() { return close(); }
  bool end_array() { return close(); }

  bool key(json::string_t& k) {
    Frame& top = stack_.back();
    top.token = detail::pointer_token(k);
    if (top.node->contains(k)) return fail(here(), "duplicate key \"" + k + "\"");
    top.key = std::move(k);
    return true;
  }

  bool parse_error(std::size_t pos, const std::string& token,
                   const nlohmann::detail::exception& ex) {
    error_offset = pos;
    error_pointer = here();
    if (ex.id == 406) {
      error = "number " + token + " is out of range (a double reaches about 1.8e308)";
    } else {
      // "[json.exception.parse_error.101] parse error at line 1, column 3: ..."
      std::string what = ex.what();
      if (auto b = what.find("] "); b != std::string::npos) what = what.substr(b + 2);
      error = what;
    }
    return false;
  }

 private:
  struct Frame {
    json* node;
    std::string key, token;
  };

  json* slot(json&& v) {
    if (stack_.empty()) {
      root = std::move(v);
      return &root;
    }
    Frame& top = stack_.back();
    if (top.node->is_array()) {
      top.node->push_back(std::move(v));
      return &top.node->back();
    }
    return &((*top.node)[top.key] = std::move(v));
  }

  bool put(json&& v) {
    slot(std::move(v));
    return true;
  }

  bool open(json&& container) {
    if (static_cast<int>(stack_.size()) >= max_depth_)
      return fail(here(), "nested deeper than " + std::to_string(max_depth_) + " levels");
    std::string token;
    if (!stack_.empty())
      token = stack_.back().node->is_array() ? std::to_string(stack_.back().node->size())
                                             : stack_.back().token;
    json* node = slot(std::move(container));
    if (!stack_.empty()) stack_.back().token = token;
    stack_.push_back({node, {}, {}});
    return true;
  }

  bool close() {
    stack_.pop_back();
    return true;
  }

  bool fail(std::string pointer, std::string message) {
    error_pointer = std::move(pointer);
    error = std::move(message);
    error_offset = std::string::npos;
    return false;
  }

  int max_depth_;
  std::vector<Frame> stack_;
};

}  // namespace

json parse_json_text(std::string_view text, int max_depth) {
  // nlohmann's reader takes a NUL byte for the end of the text and ignores
  // the rest: refuse it first, saying whether it came after a whole value.
  if (auto nul = text.find('\0'); nul != std::string_view::npos) {
    try {
      parse_json_text(text.substr(0, nul), max_depth);
    } catch (const JsonTextError& e) {
      throw JsonTextError(e.pointer(), nul, "NUL byte at offset " + std::to_string(nul));
    }
    throw JsonTextError("", nul, "NUL byte after the JSON value, at offset " + std::to_string(nul));
  }
  StrictSax sax(max_depth);
  const bool ok = json::sax_parse(text.begin(), text.end(), &sax, json::input_format_t::json,
                                  /*strict=*/true, /*ignore_comments=*/false);
  if (!ok) {
    std::string where = sax.error_pointer.empty() ? "" : " at " + sax.error_pointer;
    throw JsonTextError(sax.error_pointer, sax.error_offset, sax.error + where);
  }
  return std::move(sax.root);
}

}  // namespace otoc::codec
