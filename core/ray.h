// A ray in 3D: origin + t * direction, t >= 0, with a unit direction.
#pragma once

#include <Eigen/Core>

namespace omnilux {

struct Ray {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // unit length

  Eigen::Vector3d at(double t) const { return origin + t * direction; }
};

}  // namespace omnilux
