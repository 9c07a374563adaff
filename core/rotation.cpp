#include "core/rotation.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>

namespace omnilux {
namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

}  // namespace

Eigen::Matrix3d rotation_from_euler_deg(const std::array<double, 3>& xyz_deg) {
  const double rad = 1.0 / kDegPerRad;
  return (Eigen::AngleAxisd(xyz_deg[2] * rad, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(xyz_deg[1] * rad, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(xyz_deg[0] * rad, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

std::array<double, 3> euler_deg_from_rotation(const Eigen::Matrix3d& r) {
  // R = Rz·Ry·Rx has R(2,0) = -sin y, R(2,1) = cos y·sin x, R(2,2) = cos y·cos x,
  // R(1,0) = sin z·cos y, R(0,0) = cos z·cos y.
  const double sy = std::clamp(-r(2, 0), -1.0, 1.0);
  const double cy = std::hypot(r(0, 0), r(1, 0));
  constexpr double kGimbalLock = 1e-12;  // cos y below this: x and z are not separable
  double x = 0;
  double z = 0;
  const double y = std::atan2(sy, cy);
  if (cy > kGimbalLock) {
    x = std::atan2(r(2, 1), r(2, 2));
    z = std::atan2(r(1, 0), r(0, 0));
  } else {
    // x = 0: R = Rz(z)·Ry(±90°), whose first column row 1 / row 0 give z from R(0,1), R(1,1).
    z = std::atan2(-r(0, 1), r(1, 1));
  }
  return {x * kDegPerRad, y * kDegPerRad, z * kDegPerRad};
}

}  // namespace omnilux
