// Log setup: one process-wide spdlog logger on stderr (stdout is kept for the
// single "listening on" line that scripts read), as text or JSON lines, in UTC.
#pragma once

#include <string>

namespace otoc::server {

void setup_logging(const std::string& level, const std::string& format);

}  // namespace otoc::server
