// A strict reader of one JSON object: every field it is asked for is marked
// known, and finish() reports the rest as unknown. Errors are collected, not
// thrown, so a client learns about every bad field at once.
#pragma once

#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "otoc/spec.hpp"
#include "otoc/validate.hpp"

namespace otoc::codec::detail {

using nlohmann::json;

std::string pointer_token(const std::string& key);  // RFC 6901 escaping

class Reader {
 public:
  // `j` may be absent (nullptr): then every optional field keeps its default.
  Reader(const json* j, std::string pointer, std::vector<FieldError>& errors);

  bool present() const { return j_ != nullptr; }
  const std::string& pointer() const { return ptr_; }
  std::string child(const std::string& key) const { return ptr_ + "/" + pointer_token(key); }
  bool has(const char* key) const { return j_ && j_->contains(key); }

  // Marks `key` known and returns its value, or nullptr if absent.
  const json* field(const char* key);
  // A nested object reader (absent if the field is missing or not an object).
  Reader object(const char* key, bool required = false);
  // A reader of another value (an array's item) whose errors go with these.
  Reader nested(const json* j, std::string pointer) const {
    return Reader(j, std::move(pointer), *errors_);
  }

  void number(const char* key, double& out, bool required = false);
  void integer(const char* key, int& out);
  void payoffs(const char* key, Payoffs& out, bool required = false);
  void numbers(const char* key, std::vector<double>& out, bool required = false);
  // Reads a string that must be one of `names`; returns its index, or -1.
  int choice(const char* key, const std::vector<std::string>& names, bool required = false);
  // A field that this problem does not take.
  void forbid(const char* key, const std::string& why);

  void error(const std::string& pointer, std::string message);
  void finish();

 private:
  const json* j_;
  std::string ptr_;
  std::vector<FieldError>* errors_;
  std::set<std::string> known_;
};

}  // namespace otoc::codec::detail
