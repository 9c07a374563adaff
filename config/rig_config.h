// The whole configuration of a rig: every module's Options, as read from one TOML file.
//
// The daemon's own options live here rather than in daemon/, because config/ sits below
// daemon/ in the link graph and is the one place that maps TOML onto structs.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "core/problem.h"
#include "core/result.h"
#include "drivers/camera_options.h"
#include "pipeline/calibration/board_options.h"
#include "pipeline/hdr/hdr_options.h"
#include "pipeline/map/map_options.h"
#include "render/object_options.h"
#include "render/render_options.h"

namespace omnilux {

struct DaemonOptions {
  // Where the last good calibration, radiance map and layers are kept. Under systemd,
  // $STATE_DIRECTORY (from StateDirectory=) takes precedence.
  std::string state_dir = "/var/lib/omnilux";
  std::string log_level = "info";
  // Control API (status, metrics, rebuild) as HOST:PORT; empty disables it.
  std::string http_listen = "127.0.0.1:8480";
  // Bearer token the control API requires; mandatory on a non-loopback address.
  std::string http_token;
  // The web console's files; empty: share/omnilux/web beside the binary's folder (where
  // it is installed, or the build tree's copy).
  std::string web_dir;

  bool operator==(const DaemonOptions&) const = default;

  Problems validate() const;
};

enum class OutputKind { kWindow, kFiles, kHttp };
inline constexpr EnumNames<OutputKind, 3> kOutputKindNames{
    {{OutputKind::kWindow, "window"}, {OutputKind::kFiles, "files"}, {OutputKind::kHttp, "http"}}};
enum class ImageFileFormat { kPng, kExr };

struct OutputOptions {
  OutputKind kind = OutputKind::kFiles;
  // window
  int monitor = 0;
  bool fullscreen = false;
  // files
  std::string dir = "composites";
  int every_n = 30;
  ImageFileFormat format = ImageFileFormat::kPng;
  // http: /snapshot.png and /stream.mjpg on the control API's listener
  double stream_fps = 15;
  int jpeg_quality = 85;

  bool operator==(const OutputOptions&) const = default;

  Problems validate() const;
};

struct RigConfig {
  DaemonOptions daemon;
  std::vector<CameraOptions> cameras;
  BoardOptions board;
  HdrOptions hdr;
  MapOptions map;
  std::vector<ObjectOptions> objects;
  RenderOptions render;
  PhotometryOptions photometry;
  std::vector<OutputOptions> outputs;

  bool operator==(const RigConfig&) const = default;

  // Every module's problems, with paths from the root ("cameras[1].exposures_us"),
  // plus the checks that span sections.
  Problems validate() const;

  const CameraOptions* find_camera(const std::string& name) const;

 private:
  void check_stereo_baseline(Problems& problems) const;
};

// True for 127.0.0.0/8, ::1 and localhost.
bool is_loopback_host(const std::string& host);

// Splits "HOST:PORT" (IPv6 as "[::1]:8480"); nullopt when malformed.
struct HostPort {
  std::string host;
  int port = 0;
};
std::optional<HostPort> parse_host_port(const std::string& text);

}  // namespace omnilux
