// The photometric link between the radiance map's units (the fisheye HDR merge's
// relative radiance) and the viewport's linear pixel values, which the paper left
// uncalibrated.
//
// The board lies on the table at the world origin and both cameras see its light: the
// fisheye as the irradiance E it receives (Eq. 14 at the board, normal +z, from the
// map), the viewport as the linear value V of its white, whose radiance is ρ E / π
// (Lambertian, albedo ρ from [board]). So scale = V / (ρ E / π), per channel, taken
// pixel by pixel inside the dot grid's outline with E interpolated at the pixel's point
// of the board (the lamps light it unevenly, by ±4 % over the lab's 20 cm board): the
// scale is the median over the white pixels, those within a factor of two of the
// brightest tenth (the dots are 1/20 of the white and cover a fifth of the outline).
#pragma once

#include <array>
#include <string>
#include <utility>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/result.h"
#include "pipeline/calibration/board_options.h"
#include "pipeline/calibration/tsai_camera.h"
#include "pipeline/map/radiance_map.h"
#include "render/response_lut.h"

namespace omnilux {

// The percentile of the board's pixels (scaled by their irradiance) that the white is
// measured from, and the fraction of it below which a pixel is a dot or a dot's edge.
inline constexpr double kBoardWhitePercentile = 0.9;
inline constexpr double kBoardWhiteFraction = 0.5;

struct PhotometricLink {
  std::array<float, 3> scale = {1.f, 1.f, 1.f};  // R, G, B: viewport linear value per unit of map radiance
  Eigen::Vector3d board_linear = Eigen::Vector3d::Zero();      // V at the board's centre, R, G, B
  Eigen::Vector3d board_irradiance = Eigen::Vector3d::Zero();  // E at the board's centre, R, G, B
  int pixels = 0;                                              // board pixels measured
  int white_pixels = 0;                                        // of which white (green channel)
};

// E on the board (normal +z) at a 3 × 3 grid over its outline, interpolated bilinearly.
struct BoardIrradiance {
  Eigen::Vector2d half_extent_m = Eigen::Vector2d::Zero();
  // E, R, G, B, at (x, y) = ((i - 1) · half.x, (j - 1) · half.y), index 3 j + i.
  std::array<Eigen::Vector3d, 9> grid{};

  static BoardIrradiance uniform(const Eigen::Vector2d& half_extent_m, const Eigen::Vector3d& e);
  const Eigen::Vector3d& centre() const { return grid[4]; }
  // At a point of the board's plane; clamped to the outline.
  Eigen::Vector3d at(const Eigen::Vector2d& xy) const;
};

// Half the size of the board's dot grid (x along its columns, y along its rows): the
// outline the photometric link reads the white inside.
inline Eigen::Vector2d board_half_extent_m(const BoardOptions& board) {
  return {(board.cols - 1) * 0.5 * board.pitch_m, (board.rows - 1) * 0.5 * board.pitch_m};
}

// The map's irradiance (normal +z) at the board's grid, by importance: FEV1's lamp pixels
// as area lights (a uniform dome aliases the lab's 1 cm tubes: its E varied by ±7 %
// against the truth between board points 14 cm apart).
BoardIrradiance map_board_irradiance(const RadianceMap& map, const Eigen::Vector2d& half_extent_m);

// `frame` is the viewport image (CV_8UC3, B, G, R); the board's outline is the
// rectangle of the irradiance's half extents about the origin in z = 0. Fails with
// kInvalidInput when the board is not in the image (fewer than kMinBoardPixels pixels),
// its white is saturated or black, or E is not positive.
inline constexpr int kMinBoardPixels = 50;
Result<PhotometricLink> photometric_link_from_board(const cv::Mat& frame, const ResponseLut& response,
                                                    const TsaiCamera& viewport, double albedo,
                                                    const BoardIrradiance& irradiance);

// The flux of FEV1's clipped pixels (saturated at the shortest exposure: their radiance
// a lower bound). Only the board's absolute brightness can tell it: the light the board
// receives is E_u + f E_c, E_c the clipped pixels' share at their bound, and the link
// read at the bound gives s_b = V / (ρ E_b / π), E_b = E_u + E_c. A rig whose
// photometric sensitivity is known (the link a build without clipped light measured,
// per unit of the board frame's exposure × gain; the merge's radiance is per µs × gain
// of the fisheye's frames: PhotometryOptions) expects s; then E / E_b = s_b / s, and f = 1 + (s_b / s − 1) E_b / E_c
// per channel, at the board's centre.

// E_u and E_c of the map's clipped FEV1 pixels at the board (importance, as the link).
std::pair<BoardIrradiance, BoardIrradiance> map_board_irradiance_split(const RadianceMap& map,
                                                                       const Eigen::Vector2d& half_extent_m);

// The sensitivity a link shows (R, G, B): its scale over the board frame's exposure ×
// gain (µs). Zero when the exposure is not known.
Eigen::Vector3d link_sensitivity(const PhotometricLink& link, double board_exposure);

// f per channel (above) from the link read at the bound and the scale the rig's
// sensitivity expects for that board frame; 1 where the clipped pixels add no light.
// Not clamped: below 1 the sensitivity or the map disagrees with the board.
Eigen::Vector3d clipped_flux_factor(const PhotometricLink& at_bound, const Eigen::Vector3d& expected_scale,
                                    const BoardIrradiance& unclipped, const BoardIrradiance& clipped);

}  // namespace omnilux
