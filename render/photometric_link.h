// The photometric link between the radiance map's units (the fisheye HDR merge's
// relative radiance) and the viewport's linear pixel values, which the paper left
// uncalibrated.
//
// The board lies on the table at the world origin and both cameras see its light: the
// fisheye as the irradiance E it receives (Eq. 14 at the board, normal +z, from the
// map), the viewport as the linear value V of its white, whose radiance is ρ E / π
// (Lambertian, albedo ρ from [board]). So scale = V / (ρ E / π), per channel. V is a
// high percentile of the linearised pixels inside the dot grid's outline: the dots are
// dark and cover a minority of it, so the percentile lands on the white.
#pragma once

#include <array>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/result.h"
#include "pipeline/radiance_map.h"
#include "pipeline/tsai_camera.h"
#include "render/response_lut.h"

namespace omnilux {

// The percentile of the board's pixels taken as its white.
inline constexpr double kBoardWhitePercentile = 0.75;

struct PhotometricLink {
  std::array<float, 3> scale = {1.f, 1.f, 1.f};  // R, G, B: viewport linear value per unit of map radiance
  Eigen::Vector3d board_linear = Eigen::Vector3d::Zero();      // V, R, G, B
  Eigen::Vector3d board_irradiance = Eigen::Vector3d::Zero();  // E, R, G, B
  int pixels = 0;                                              // board pixels measured
};

// The map's irradiance on the table at `point` (normal +z) by a uniform dome of the
// given frequency.
Eigen::Vector3d map_table_irradiance(const RadianceMap& map, const Eigen::Vector3d& point, int dome_frequency = 32);

// `frame` is the viewport image (CV_8UC3, B, G, R); the board's outline is the
// rectangle of half extents `half_extent_m` about the origin in z = 0. Fails with
// kInvalidInput when the board is not in the image (fewer than kMinBoardPixels pixels),
// its white is saturated or black, or E is not positive.
inline constexpr int kMinBoardPixels = 50;
Result<PhotometricLink> photometric_link_from_board(const cv::Mat& frame, const ResponseLut& response,
                                                    const TsaiCamera& viewport, const Eigen::Vector2d& half_extent_m,
                                                    double albedo, const Eigen::Vector3d& board_irradiance);

}  // namespace omnilux
