#include "otoc/server/logging.hpp"

#include "ids.hpp"

#include <chrono>
#include <memory>
#include <mutex>
#include <string>

#include <unistd.h>

#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

namespace otoc::server {
namespace {

// JSON lines need the message escaped, which a pattern cannot do.
class JsonFormatter final : public spdlog::formatter {
 public:
  void format(const spdlog::details::log_msg& msg, spdlog::memory_buf_t& dest) override {
    using namespace std::chrono;
    auto ms = duration_cast<milliseconds>(msg.time.time_since_epoch()).count();
    auto ts = iso8601(ms);
    nlohmann::ordered_json line = {{"ts", ts},
                                   {"level", spdlog::level::to_string_view(msg.level).data()},
                                   {"msg", std::string(msg.payload.data(), msg.payload.size())}};
    auto text = line.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
    dest.append(text.data(), text.data() + text.size());
    dest.push_back('\n');
  }
  std::unique_ptr<spdlog::formatter> clone() const override {
    return std::make_unique<JsonFormatter>();
  }
};

// stderr without a write(2) per line: lines are collected and written in
// blocks, at least once a second and at once for warnings and errors. With a
// line per request, the per-line system call was a tenth of a poll's cost.
class BufferedStderrSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  ~BufferedStderrSink() override { flush_(); }  // spdlog::shutdown() drops without flushing

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    spdlog::memory_buf_t line;
    formatter_->format(msg, line);
    buffer_.append(line.data(), line.size());
    if (buffer_.size() > 32 * 1024) flush_();
  }
  void flush_() override {
    std::size_t off = 0;
    while (off < buffer_.size()) {
      auto n = ::write(2, buffer_.data() + off, buffer_.size() - off);
      if (n <= 0) break;
      off += static_cast<std::size_t>(n);
    }
    buffer_.clear();
  }

 private:
  std::string buffer_;
};

}  // namespace

void setup_logging(const std::string& level, const std::string& format) {
  // Not registered by name, so tests may call this more than once.
  auto logger = std::make_shared<spdlog::logger>("otoc", std::make_shared<BufferedStderrSink>());
  if (format == "json")
    logger->set_formatter(std::make_unique<JsonFormatter>());
  else
    logger->set_formatter(std::make_unique<spdlog::pattern_formatter>(
        "%Y-%m-%dT%H:%M:%S.%eZ %^%l%$ %v", spdlog::pattern_time_type::utc));
  logger->set_level(spdlog::level::from_str(level));
  logger->flush_on(spdlog::level::warn);
  spdlog::set_default_logger(logger);  // registers it, so flush_every reaches it
  spdlog::flush_every(std::chrono::seconds(1));
}

}  // namespace otoc::server
