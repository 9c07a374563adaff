// Logging: one spdlog logger per module ("drivers", "pipeline", ...), all writing to one
// sink: the systemd journal when run under systemd (JOURNAL_STREAM is set), stderr
// otherwise.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <spdlog/spdlog.h>

namespace omnilux {

// Chooses the sink and the level for every logger, existing and future. Call once from
// main before threads start; loggers fetched before it write to stderr.
void init_logging(spdlog::level::level_enum level);

// The logger of a module, created on first use with the current sink and level.
std::shared_ptr<spdlog::logger> module_logger(const std::string& module);

// "trace", "debug", "info", "warn", "error", "critical", "off".
std::optional<spdlog::level::level_enum> parse_log_level(std::string_view name);

// The accepted names of parse_log_level, in order of severity.
const std::vector<std::string>& log_level_names();

// True when stderr is connected to the systemd journal.
bool running_under_journal();

}  // namespace omnilux
