// What a camera is asked to deliver, and the answer of its negotiation, after libcamera's
// CameraConfiguration::validate(): Valid, Adjusted (with what will really be used) or
// Invalid (with the reason).
#pragma once

#include <string>

#include "drivers/camera_options.h"
#include "drivers/pixel_format.h"

namespace omnilux {

struct StreamConfig {
  PixelFormat pixel_format = PixelFormat::kRgb8;
  int width = 0;   // 0: the device's default
  int height = 0;  // 0: the device's default
  double frame_rate_hz = 30.0;
  double exposure_us = 0;  // 0: leave the camera's setting
  double gain = 1.0;

  bool operator==(const StreamConfig&) const = default;

  // The stream a [[cameras]] entry asks for.
  static StreamConfig from_options(const CameraOptions& options);
};

enum class ConfigStatus { kValid, kAdjusted, kInvalid };

struct ConfigCheck {
  ConfigStatus status = ConfigStatus::kInvalid;
  // Valid and Adjusted: what configure() will use, every field set (no 0 width/height).
  StreamConfig config;
  // Adjusted: every changed field, "width 0 -> 1280, exposure_us 1000 -> 998.4".
  // Invalid: the reason.
  std::string message;
};

// "field old -> new" for each field that differs, comma-separated; empty when equal.
std::string describe_adjustments(const StreamConfig& requested, const StreamConfig& adjusted);

}  // namespace omnilux
