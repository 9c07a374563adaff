// One correspondence for camera calibration: a known world point and where it images.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace omnilux {

struct CalibrationPoint {
  Eigen::Vector3d world = Eigen::Vector3d::Zero();  // world units (metres; mm in Willson's files)
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // frame-buffer pixel, centres on integers
};

using CalibrationPoints = std::vector<CalibrationPoint>;

}  // namespace omnilux
