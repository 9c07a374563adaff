// The one Euler-angle convention of omnilux: rotation_deg = [x, y, z] in a config means
// R = Rz(z)·Ry(y)·Rx(x) (rotate about x first, then y, then z, all about fixed axes).
#pragma once

#include <array>

#include <Eigen/Core>

namespace omnilux {

// R = Rz(z)·Ry(y)·Rx(x) from angles in degrees.
Eigen::Matrix3d rotation_from_euler_deg(const std::array<double, 3>& xyz_deg);

// The inverse of rotation_from_euler_deg for a proper rotation: angles in degrees with
// y in [-90, 90]. At y = ±90 (gimbal lock) x is set to 0 and z carries the rest.
std::array<double, 3> euler_deg_from_rotation(const Eigen::Matrix3d& rotation);

}  // namespace omnilux
