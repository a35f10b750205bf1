#include "reader.hpp"

#include <cmath>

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
