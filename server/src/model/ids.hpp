// Job ids and timestamps.
#pragma once

#include <cstdint>
#include <string>

namespace otoc::server {

// 26 characters of Crockford base32, ULID layout: 48 bits of Unix milliseconds
// then 80 random bits. Ids sort by creation time (newest-first listing is an
// index scan) and are unguessable enough that ids are not handed out by count.
// Within one millisecond the random part is incremented, so order is strict.
std::string new_job_id();

bool looks_like_job_id(const std::string&);

std::int64_t now_ms();

// ISO-8601 UTC with milliseconds: 2026-12-13T09:15:02.123Z
std::string iso8601(std::int64_t unix_ms);

}  // namespace otoc::server
