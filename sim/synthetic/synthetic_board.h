// Synthetic calibration data with known truth, for tests and benchmarks (after COLMAP's
// scene/synthetic.h): a camera looking at the board, the board's projected features
// with seeded noise, and an antialiased image of the board through a Tsai camera.
#pragma once

#include <cstdint>

#include <opencv2/core.hpp>

#include "pipeline/calibration/board_layout.h"
#include "pipeline/calibration/calibration_point.h"
#include "pipeline/calibration/tsai_camera.h"

namespace omnilux {

// A camera `distance_m` from the board's origin, looking at it with its optical axis
// `tilt_deg` from the board's normal (0: straight down), from the -y side turned by
// `azimuth_deg` about z, with the board's +y pointing up in the image at azimuth 0.
// Square pixels, f in pixels (dx = dy = 1), κ1 in pixels⁻², centre in the middle.
TsaiCamera board_viewing_camera(double tilt_deg, double distance_m, double focal_px, int width, int height,
                                double kappa1 = 0.0, double azimuth_deg = 0.0);

// The features' exact images, plus independent Gaussian noise of `noise_px` per
// coordinate (seeded).
CalibrationPoints synthetic_points(const TsaiCamera& camera, const std::vector<BoardFeature>& features, double noise_px,
                                   uint64_t seed);

struct BoardRenderOptions {
  double paper = 0.85;       // grey level of the board's white, 0..1
  double ink = 0.08;         // grey level of the dots (or black squares)
  double table = 0.35;       // grey level around the board
  double margin_pitches = 1.0;  // white border around the outer features, in pitches
  int supersampling = 4;     // samples per pixel along each axis
  double blur_sigma_px = 0;  // Gaussian blur after sampling (defocus)
  double noise_sigma = 0;    // Gaussian intensity noise, in grey levels 0..1
  uint64_t seed = 1;

  bool operator==(const BoardRenderOptions&) const = default;
};

// An 8-bit grey image of the board seen by `camera` (camera.intrinsics.width × height).
cv::Mat render_board_image(const TsaiCamera& camera, const BoardOptions& board, const BoardRenderOptions& options = {});

}  // namespace omnilux
