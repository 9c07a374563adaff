// The table top as the virtual objects' undersides see it.
//
// The fisheye cameras look up from the table and never see it, but the viewport does:
// its frame, linearised by the viewport's response and divided by the photometric
// scale, is the table's radiance in the map's units (the table is taken as Lambertian,
// so it looks the same from the objects as from the viewport). A point of the table
// the viewport does not see takes the median of what it does see.
#pragma once

#include <array>
#include <optional>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "pipeline/calibration/tsai_camera.h"
#include "render/response_lut.h"

namespace omnilux {

// The half size of the table when [render] table_extent_m leaves it unbounded: a plane
// far wider than any lab table, which closes the view below the horizon.
inline constexpr double kUnboundedTableHalfM = 10.0;

struct TablePatch {
  Eigen::Vector2d min_m = Eigen::Vector2d::Zero();  // world x, y extent of the rectangle at z = 0
  Eigen::Vector2d max_m = Eigen::Vector2d::Zero();
  Eigen::Vector3f radiance = Eigen::Vector3f::Zero();  // R, G, B where the image does not reach
  // The table's radiance per viewport pixel (CV_32FC3, B, G, R) and the camera that
  // took it; empty: `radiance` everywhere.
  cv::Mat image;
  cv::Mat image_mask;  // CV_8UC1, non-zero where the image is the table's
  std::optional<TsaiCamera> camera;

  // Radiance (R, G, B) at a point of z = 0 inside the extent.
  Eigen::Vector3f radiance_at(const Eigen::Vector3d& point) const;
};

// The table from the viewport's frame (CV_8UC3, B, G, R): extent {xmin, ymin, xmax,
// ymax} in metres, all zero for an unbounded table; `scale` the photometric link's (R,
// G, B: linear value per unit of map radiance, positive). Pixels whose ray misses the
// table's extent, and saturated or black ones, are not the table's.
TablePatch table_patch_from_frame(const cv::Mat& frame, const ResponseLut& response, const std::array<float, 3>& scale,
                                  const TsaiCamera& viewport, const std::array<double, 4>& extent_m);

}  // namespace omnilux
