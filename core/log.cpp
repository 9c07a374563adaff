#include "core/log.h"

#include <cstdlib>
#include <mutex>
#include <vector>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/systemd_sink.h>

namespace omnilux {
namespace {

struct LogState {
  std::mutex mutex;
  spdlog::sink_ptr sink;
  spdlog::level::level_enum level = spdlog::level::info;
};

LogState& state() {
  static LogState s;
  return s;
}

spdlog::sink_ptr default_sink() { return std::make_shared<spdlog::sinks::stderr_color_sink_mt>(); }

}  // namespace

bool running_under_journal() { return std::getenv("JOURNAL_STREAM") != nullptr; }

void init_logging(spdlog::level::level_enum level) {
  LogState& s = state();
  std::lock_guard lock(s.mutex);
  if (running_under_journal()) {
    // The journal adds its own timestamp and priority; the sink maps levels to priorities.
    s.sink = std::make_shared<spdlog::sinks::systemd_sink_mt>("omnilux");
    s.sink->set_pattern("[%n] %v");
  } else {
    s.sink = default_sink();
    s.sink->set_pattern("%Y-%m-%d %H:%M:%S.%e %^%-5l%$ [%n] %v");
  }
  s.level = level;
  spdlog::apply_all([&](const std::shared_ptr<spdlog::logger>& logger) {
    logger->sinks().assign(1, s.sink);
    logger->set_level(level);
  });
}

std::shared_ptr<spdlog::logger> module_logger(const std::string& module) {
  LogState& s = state();
  std::lock_guard lock(s.mutex);
  if (auto existing = spdlog::get(module)) return existing;
  if (!s.sink) {
    s.sink = default_sink();
    s.sink->set_pattern("%Y-%m-%d %H:%M:%S.%e %^%-5l%$ [%n] %v");
  }
  auto logger = std::make_shared<spdlog::logger>(module, s.sink);
  logger->set_level(s.level);
  spdlog::register_logger(logger);
  return logger;
}

const std::vector<std::string>& log_level_names() {
  static const std::vector<std::string> names = {"trace", "debug", "info", "warn", "error", "critical", "off"};
  return names;
}

std::optional<spdlog::level::level_enum> parse_log_level(std::string_view name) {
  const auto& names = log_level_names();
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] == name) return static_cast<spdlog::level::level_enum>(i);
  }
  return std::nullopt;
}

}  // namespace omnilux
