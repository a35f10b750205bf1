#include "otoc/codec/provenance.hpp"

#include <openssl/evp.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "otoc/codec/codec.hpp"
#include "otoc_build_info.hpp"

namespace otoc::codec {
namespace {

using nlohmann::json;

// ECMAScript's Number::toString (ECMA-262, 7.1.12.1) of a finite double:
// the shortest digits that read back as it, placed by its exponent.
std::string es_number(double v) {
  if (!std::isfinite(v)) throw std::invalid_argument("canonical_text: a number is not finite");
  if (v == 0) return "0";  // -0 too
  char buf[64];
  const auto [end, ec] =
      std::to_chars(buf, buf + sizeof buf, std::abs(v), std::chars_format::scientific);
  const std::string text(buf, end);  // d[.ddd]e±XX
  const auto e = text.find('e');
  std::string digits;
  for (char c : text.substr(0, e))
    if (c != '.') digits += c;
  const int k = static_cast<int>(digits.size());
  const int n = std::stoi(text.substr(e + 1)) + 1;  // v = 0.digits * 10^n
  std::string out;
  if (k <= n && n <= 21) {
    out = digits + std::string(static_cast<std::size_t>(n - k), '0');
  } else if (0 < n && n <= 21) {
    out = digits.substr(0, static_cast<std::size_t>(n)) + "." +
          digits.substr(static_cast<std::size_t>(n));
  } else if (-6 < n && n <= 0) {
    out = "0." + std::string(static_cast<std::size_t>(-n), '0') + digits;
  } else {
    out = digits.substr(0, 1);
    if (k > 1) out += "." + digits.substr(1);
    out += n - 1 >= 0 ? "e+" : "e-";
    out += std::to_string(std::abs(n - 1));
  }
  return v < 0 ? "-" + out : out;
}

// A key's UTF-16 code units, by which JCS sorts keys.
std::u16string utf16(const std::string& s) {
  std::u16string out;
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    char32_t cp;
    std::size_t len;
    if (c < 0x80)
      cp = c, len = 1;
    else if (c < 0xE0)
      cp = c & 0x1F, len = 2;
    else if (c < 0xF0)
      cp = c & 0x0F, len = 3;
    else
      cp = c & 0x07, len = 4;
    for (std::size_t j = 1; j < len && i + j < s.size(); ++j)
      cp = (cp << 6) | (static_cast<unsigned char>(s[i + j]) & 0x3F);
    i += len;
    if (cp >= 0x10000) {
      cp -= 0x10000;
      out += static_cast<char16_t>(0xD800 + (cp >> 10));
      out += static_cast<char16_t>(0xDC00 + (cp & 0x3FF));
    } else {
      out += static_cast<char16_t>(cp);
    }
  }
  return out;
}

// A string as JSON.stringify writes it: ", \ and the control characters
// escaped (the short forms where JSON has them), everything else as it is.
void write_string(const std::string& s, std::string& out) {
  static const char* const hex = "0123456789abcdef";
  out += '"';
  for (char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\b': out += "\\b"; break;
      case '\f': out += "\\f"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (c < 0x20) {
          out += "\\u00";
          out += hex[c >> 4];
          out += hex[c & 0xF];
        } else {
          out += ch;
        }
    }
  }
  out += '"';
}

void write(const json& j, std::string& out) {
  switch (j.type()) {
    case json::value_t::object: {
      // nlohmann's object is ordered by the keys' bytes, which is their
      // UTF-16 order unless a key holds a character beyond U+FFFF or one
      // from U+E000 up (UTF-16 puts surrogates before those).
      std::vector<std::pair<std::u16string, json::const_iterator>> keys;
      bool reorder = false;
      for (auto it = j.begin(); it != j.end(); ++it) {
        for (unsigned char c : it.key()) reorder |= c >= 0xEE;
        keys.emplace_back(std::u16string(), it);
      }
      if (reorder) {
        for (auto& [k, it] : keys) k = utf16(it.key());
        std::stable_sort(keys.begin(), keys.end(),
                         [](const auto& a, const auto& b) { return a.first < b.first; });
      }
      out += '{';
      for (std::size_t i = 0; i < keys.size(); ++i) {
        if (i) out += ',';
        write_string(keys[i].second.key(), out);
        out += ':';
        write(*keys[i].second, out);
      }
      out += '}';
      break;
    }
    case json::value_t::array:
      out += '[';
      for (std::size_t i = 0; i < j.size(); ++i) {
        if (i) out += ',';
        write(j[i], out);
      }
      out += ']';
      break;
    case json::value_t::number_integer:
      out += es_number(static_cast<double>(j.get<json::number_integer_t>()));
      break;
    case json::value_t::number_unsigned:
      out += es_number(static_cast<double>(j.get<json::number_unsigned_t>()));
      break;
    case json::value_t::number_float: out += es_number(j.get<double>()); break;
    case json::value_t::string: write_string(j.get_ref<const std::string&>(), out); break;
    default: out += j.dump(); break;  // true, false, null
  }
}

}  // namespace

const char* version() { return OTOC_BUILD_VERSION; }
const char* commit() { return OTOC_BUILD_COMMIT; }

std::string canonical_text(const json& j) {
  std::string out;
  write(j, out);
  return out;
}

std::string sha256_hex(std::string_view text) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int size = 0;
  if (EVP_Digest(text.data(), text.size(), digest, &size, EVP_sha256(), nullptr) != 1)
    throw std::runtime_error("sha256: OpenSSL's digest failed");
  static const char* const hex = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < size; ++i) {
    out += hex[digest[i] >> 4];
    out += hex[digest[i] & 0xF];
  }
  return out;
}

Provenance provenance(const ProblemSpec& spec) {
  Provenance p;
  p.spec_sha256 = sha256_hex(canonical_text(to_json(spec)));
  return p;
}

Provenance provenance(const SimulationSpec& spec) {
  Provenance p;
  p.spec_sha256 = sha256_hex(canonical_text(to_json(spec)));
  return p;
}

Provenance parse_provenance(const json& j) {
  Provenance p;
  p.otoc_version = j.at("otoc_version").get<std::string>();
  p.otoc_commit = j.at("otoc_commit").get<std::string>();
  p.spec_sha256 = j.at("spec_sha256").get<std::string>();
  return p;
}

}  // namespace otoc::codec
