// Radiance images of the simulated scene through any camera model: n × n stratified,
// jittered samples per pixel, averaged (a box filter: the pixel integrates the light
// over its area), ray cast in rows on every core.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "core/ray.h"
#include "sim/sim_scene.h"

namespace omnilux {

// The world ray that images at a point of the image (pixel units, pixel centres at
// integer coordinates), or nothing where the camera sees nothing (outside a fisheye's
// field). Called from several threads at once.
using PixelRayFunction = std::function<std::optional<Ray>(const Eigen::Vector2d& pixel)>;

struct RadianceRenderOptions {
  int width = 0;
  int height = 0;
  int supersampling = 2;   // n: n × n samples per pixel
  bool board = false;      // the calibration board lies on the table
  std::uint64_t seed = 0;  // the jitter of the samples
};

// CV_32FC3 (B, G, R) of the mean radiance over each pixel; samples without a ray count
// as zero.
cv::Mat render_radiance(const SimScene& scene, const PixelRayFunction& ray_of, const RadianceRenderOptions& options);

}  // namespace omnilux
