// Radiance images of the simulated scene through any camera model: n × n stratified,
// jittered samples per pixel, averaged (a box filter: the pixel integrates the light
// over its area), ray cast in rows on every core. A pixel about which the first samples
// (its own and its eight neighbours') differ by more than `edge_contrast` times (the
// edge of a lamp or a window: three orders of magnitude within a pixel) is sampled again
// m × m: four jittered samples put a lamp's edge pixel anywhere within ±10 % of its
// covered area, a noise of a tenth of the lamp's level that moved the sub-pixel corners
// fitted to a strip lamp's ends by half a pixel.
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
  int supersampling = 2;       // n: n × n samples per pixel
  int edge_supersampling = 0;  // m: m × m samples for a high-contrast pixel; ≤ n: none
  double edge_contrast = 16;   // brightest over darkest first sample (green) about a pixel that makes it one
  bool board = false;          // the calibration board lies on the table
  const HeldBoard* held_board = nullptr;  // the calibration board held in the air (SimScene::hold_board)
  std::uint64_t seed = 0;      // the jitter of the samples
};

// CV_32FC3 (B, G, R) of the mean radiance over each pixel; samples without a ray count
// as zero.
cv::Mat render_radiance(const SimScene& scene, const PixelRayFunction& ray_of, const RadianceRenderOptions& options);

}  // namespace omnilux
