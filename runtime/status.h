// What the running daemon is doing, collected once per request (Daemon::snapshot()) and
// rendered two ways: the JSON of GET /status and the Prometheus text of GET /metrics,
// so the two always describe the same moment.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/rig_config.h"
#include "runtime/camera_worker.h"
#include "runtime/error_log.h"
#include "runtime/files_output.h"
#include "runtime/latency_stats.h"
#include "runtime/live_compositor.h"
#include "runtime/map_builder.h"
#include "runtime/map_slot.h"

namespace omnilux {

struct StatusSnapshot {
  double uptime_s = 0;
  std::int64_t unix_ms = 0;  // when it was taken

  // The config in use and its reloads.
  std::string config_file;
  std::int64_t config_loaded_unix_ms = 0;
  std::uint64_t reloads_ok = 0;
  std::uint64_t reloads_failed = 0;
  std::string last_reload_error;
  std::string state_dir;  // empty: no state folder
  double light_change_threshold = 0;
  double rebuild_interval_s = 0;

  std::vector<CameraWorkerStatus> cameras;
  LiveCompositorStatus compositor;
  LatencyHistogram latency;  // the compositor's, since start

  struct HttpOutput {
    std::string address;  // host:port
    bool images = false;
  };
  std::vector<FilesOutputStatus> files;
  std::optional<HttpOutput> http;
  std::vector<OutputOptions> windows;  // the config's window outputs

  std::shared_ptr<const PublishedMap> map;  // null: none yet
  MapBuilderStatus builder;

  std::uint64_t errors_total = 0;
  std::vector<ErrorEntry> recent_errors;
};

// GET /status.
nlohmann::json status_json(const StatusSnapshot& s);

// GET /metrics (the daemon's families; the control server adds its own).
std::string status_prometheus(const StatusSnapshot& s);

}  // namespace omnilux
