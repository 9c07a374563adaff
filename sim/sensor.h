// The simulated sensor: exposure, shot and read noise, saturation, the response curve
// and quantisation, applied to a radiance image.
//
//   x      = L · factor · (exposure_us · 1e-6) · gain · sensitivity    (1 = full scale)
//   noisy  = gain · (e + √e · N₁) / full_well + read_noise · N₂ / full_well,  e = x / gain · full_well
//   v      = response(clamp(noisy, 0, 1))
//   code   = round(v · (2^bits − 1))
//
// `factor` is the lens's relative response per pixel (the fisheye's falloff and
// vignetting), 1 for the viewport. The noise of pixel (x, y, channel) is a pure function
// of (noise key, pixel, channel), so a frame is the same for a key whatever the threads.
#pragma once

#include <cstdint>

#include <opencv2/core/mat.hpp>

#include "sim/scene_options.h"

namespace omnilux {

// v = response(x) for x in [0, 1] (clamped outside), and its inverse for v in [v(0), 1].
double apply_response(const ResponseOptions& response, double x);
double invert_response(const ResponseOptions& response, double v);

// Largest code of a bit depth: 255, 4095 or 65535.
int max_code(int bit_depth);

struct ExposureSettings {
  double exposure_us = 0;
  double gain = 1;
};

// The noiseless normalised signal x (before clipping) of a radiance image (CV_32FC3, or
// CV_32FC1 for a mono sensor) at these settings; `factor` is CV_32FC1 of the same size,
// or empty for 1.
cv::Mat sensor_signal(const cv::Mat& radiance, const cv::Mat& factor, const SensorOptions& sensor,
                      const ExposureSettings& settings);

// The codes the sensor records: 8-bit for 8 bits, 16-bit (codes up to 2^bits − 1) for
// 12 and 16 bits, with the radiance's channels in its order.
cv::Mat expose(const cv::Mat& radiance, const cv::Mat& factor, const SensorOptions& sensor,
               const ExposureSettings& settings, std::uint64_t noise_key);

}  // namespace omnilux
