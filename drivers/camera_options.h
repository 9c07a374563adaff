// Options of one camera of the rig: a [[cameras]] entry of the config.
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "core/problem.h"
#include "drivers/pixel_format.h"

namespace omnilux {

enum class CameraRole { kViewport, kFisheye };
enum class DriverKind { kReplay, kSim, kV4l2, kAravis, kLibcamera };

// The config names: "replay", "sim", "v4l2", "aravis", "libcamera".
std::string_view driver_kind_name(DriverKind kind);
std::string_view camera_role_name(CameraRole role);

// Where a fisheye capture is taken: the paper's C1 and C2.
struct CapturePosition {
  std::string tag;                                // "C1" or "C2"
  std::array<double, 3> position_m = {0, 0, 0};   // world (board) frame, metres
  // Orientation of the camera in the world, R = Rz(z)·Ry(y)·Rx(x), degrees. Zero means
  // the optical axis points up (+z of the world), the image x axis along world +x.
  std::array<double, 3> rotation_deg = {0, 0, 0};

  bool operator==(const CapturePosition&) const = default;
};

struct CameraOptions {
  std::string name;
  CameraRole role = CameraRole::kViewport;
  DriverKind driver = DriverKind::kReplay;
  // Backend-specific device: a recording folder (replay), a scene file (sim), a device
  // node (v4l2), a device id (aravis), a camera id (libcamera). Empty: the first found.
  std::string device;
  PixelFormat pixel_format = PixelFormat::kRgb8;
  int width = 0;   // 0: the driver's default
  int height = 0;  // 0: the driver's default
  double exposure_us = 0;              // streaming exposure; 0: leave the camera's setting
  std::vector<double> exposures_us;    // fisheye bracket, strictly increasing
  double gain = 1.0;                   // linear analogue gain
  double frame_rate_hz = 30.0;
  std::vector<CapturePosition> positions;  // fisheye only
  std::string intrinsics_file;             // calibration JSON; empty: calibrate at start

  bool operator==(const CameraOptions&) const = default;

  Problems validate() const;
};

}  // namespace omnilux
