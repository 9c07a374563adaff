// `omnilux run`: the daemon as a process. It blocks SIGTERM, SIGINT and SIGHUP before
// any thread starts and takes them synchronously on the main thread, which also drives
// the window output (GLFW wants the main thread):
// - SIGTERM, SIGINT: stop within the budget (2 s) and exit 0;
// - SIGHUP: read and validate the config file again; on any problem keep the running
//   config (logged, in /status); otherwise apply what changed.
// A bounded run (max_frames) ends by itself once that many frames were composited with
// the map, or when a rebuild fails while there is no map: status 2 when an input file
// (a recording, a calibration frame, a mesh) cannot be used, 1 for a failure at run time.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <optional>

#include "app/map_pipeline.h"

namespace omnilux {

struct ServeOptions {
  std::filesystem::path config_file;
  std::uint64_t max_frames = 0;
  std::chrono::milliseconds stop_budget{2000};
  // Applies the config's [daemon] log_level (false when the command line set one).
  bool config_log_level = true;
  PipelineFactory make_pipeline;
};

// Returns the exit status: 0, 1 (runtime failure), 2 (bad config or input file).
int serve(const ServeOptions& options);

}  // namespace omnilux
