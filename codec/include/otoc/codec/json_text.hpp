// The one strict reader of JSON text from outside (request bodies): exactly
// one JSON value, nesting at most kMaxJsonDepth levels, no duplicate keys in
// an object, nothing after the value (a NUL byte included), and numbers
// within the range of a double. An error names its place as a JSON pointer.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace otoc::codec {

inline constexpr int kMaxJsonDepth = 64;  // 64 nested arrays or objects pass, 65 do not

class JsonTextError : public std::runtime_error {
 public:
  JsonTextError(std::string pointer, std::size_t offset, const std::string& message)
      : std::runtime_error(message), pointer_(std::move(pointer)), offset_(offset) {}
  // Where: the value being read when it went wrong ("" = the whole text),
  // and the byte offset in the text.
  const std::string& pointer() const { return pointer_; }
  std::size_t offset() const { return offset_; }

 private:
  std::string pointer_;
  std::size_t offset_;
};

// Throws JsonTextError. A number written with a fraction or an exponent
// whose value is a whole number of magnitude at most 2^53 (2.0, 1e3) is
// read as that integer, so that equal values are equal JSON (and serialise
// alike): 2 and 2.0 are one value.
nlohmann::json parse_json_text(std::string_view text, int max_depth = kMaxJsonDepth);

}  // namespace otoc::codec
