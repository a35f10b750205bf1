#include "ids.hpp"

#include <chrono>
#include <ctime>
#include <mutex>
#include <stdexcept>

#include <sys/random.h>
#include <cerrno>

namespace otoc::server {
namespace {
constexpr char kAlphabet[] = "0123456789ABCDEFGHJKMNPQRSTVWXYZ";

std::uint64_t random_u64() {
  std::uint64_t v = 0;
  auto* p = reinterpret_cast<unsigned char*>(&v);
  std::size_t got = 0;
  while (got < sizeof v) {
    const ssize_t n = ::getrandom(p + got, sizeof v - got, 0);
    if (n > 0)
      got += static_cast<std::size_t>(n);
    else if (errno != EINTR)
      throw std::runtime_error("getrandom failed");
  }
  return v;
}
}  // namespace

// 48 bits of milliseconds and 80 bits from the kernel's CSPRNG. Ids made in
// one millisecond must still sort in order of creation (the registry and the
// list's cursors rely on it), so such an id adds a random amount of up to
// 2^64 to the previous one's random bits instead of drawing them afresh:
// adjacent ids differ by an amount nobody can guess (1 in 2^64), never by one.
std::string new_job_id() {
  static std::mutex mu;
  static std::uint64_t last_ms = 0, hi = 0, lo = 0;  // 16 + 64 random bits

  std::lock_guard lock(mu);
  auto ms = static_cast<std::uint64_t>(now_ms());
  if (ms <= last_ms) {
    const std::uint64_t step = (random_u64() | 1);  // at least 1
    const std::uint64_t before = lo;
    lo += step;
    if (lo < before) ++hi;
    if (hi > 0xFFFF) {  // 2^80 used up within one millisecond: borrow the next
      ms = ++last_ms;
      hi = random_u64() & 0x7FFF;  // leaves room for increments
      lo = random_u64();
    } else {
      ms = last_ms;  // clock went back or same millisecond: stay monotonic
    }
  } else {
    last_ms = ms;
    hi = random_u64() & 0x7FFF;
    lo = random_u64();
  }
  // 128 bits = 48 time + 16 hi + 64 lo, written as 26 base32 digits (130 bits,
  // the top two always zero) from the least significant end.
  std::string id(26, '0');
  std::uint64_t w_hi = (ms << 16) | hi, w_lo = lo;
  for (int i = 25; i >= 0; --i) {
    id[static_cast<size_t>(i)] = kAlphabet[w_lo & 31];
    w_lo = (w_lo >> 5) | (w_hi << 59);
    w_hi >>= 5;
  }
  return id;
}

bool looks_like_job_id(const std::string& s) {
  if (s.size() != 26) return false;
  for (char c : s)
    if (std::string_view(kAlphabet).find(c) == std::string_view::npos) return false;
  return true;
}

std::int64_t now_ms() {
  using namespace std::chrono;
  return duration_cast<milliseconds>(system_clock::now().time_since_epoch()).count();
}

std::string iso8601(std::int64_t unix_ms) {
  std::time_t secs = static_cast<std::time_t>(unix_ms / 1000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[80];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<int>(unix_ms % 1000));
  return buf;
}

}  // namespace otoc::server
