// One image from a camera, with what the camera really did to take it.
#pragma once

#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

#include "drivers/pixel_format.h"

namespace omnilux {

struct Frame {
  // The pixels in the frame's native layout (see pixel_format_cv_type): Bayer frames are
  // not demosaiced, YUYV is not converted. Frames own their pixels: a backend that fills
  // the image from a device buffer copies it (or clones) before handing it on.
  cv::Mat image;
  PixelFormat pixel_format = PixelFormat::kMono8;
  int width = 0;   // pixels; equals image.cols
  int height = 0;  // pixels; equals image.rows

  // The exposure asked for when this frame was taken, and the one the sensor applied:
  // from the driver's per-frame metadata when it has any, otherwise from the value read
  // back after setting it, once the backend's control latency has passed (see
  // Camera::capture_bracket). 0 means unknown (the camera's own setting was left alone).
  double requested_exposure_us = 0;
  double exposure_us = 0;
  double gain = 0;  // linear analogue gain applied; 0 unknown

  // When the exposure ended (or, when the device cannot say, when the frame arrived), in
  // nanoseconds of the host's CLOCK_MONOTONIC (std::chrono::steady_clock), so frames of
  // different cameras compare. Backends convert device clocks to it; replay maps the
  // recorded times onto it.
  std::int64_t timestamp_ns = 0;
  // The device's frame counter, strictly increasing within one start()..stop(); gaps
  // mean frames the device or its transport lost.
  std::uint64_t sequence = 0;
  std::string camera;  // CameraOptions::name of the camera that took it
};

}  // namespace omnilux
