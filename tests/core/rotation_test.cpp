#include "core/rotation.h"

#include <gtest/gtest.h>

#include <Eigen/Core>

namespace omnilux {
namespace {

TEST(Rotation, EulerConventionAgainstHandValues) {
  constexpr double kTol = 1e-15;  // exact trigonometry of right angles, up to rounding of π
  // Rx(90) maps +y to +z.
  Eigen::Vector3d v = rotation_from_euler_deg({90, 0, 0}) * Eigen::Vector3d::UnitY();
  EXPECT_NEAR((v - Eigen::Vector3d::UnitZ()).norm(), 0, kTol);
  // Ry(90) maps +z to +x.
  v = rotation_from_euler_deg({0, 90, 0}) * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR((v - Eigen::Vector3d::UnitX()).norm(), 0, kTol);
  // Rz(90) maps +x to +y.
  v = rotation_from_euler_deg({0, 0, 90}) * Eigen::Vector3d::UnitX();
  EXPECT_NEAR((v - Eigen::Vector3d::UnitY()).norm(), 0, kTol);
  // Order: Rz(90)·Rx(90) takes +y first to +z (by x), which z leaves alone.
  v = rotation_from_euler_deg({90, 0, 90}) * Eigen::Vector3d::UnitY();
  EXPECT_NEAR((v - Eigen::Vector3d::UnitZ()).norm(), 0, kTol);
  // ... and +z to -y (by x), then to +x (by z).
  v = rotation_from_euler_deg({90, 0, 90}) * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR((v - Eigen::Vector3d::UnitX()).norm(), 0, kTol);
}

TEST(Rotation, EulerRoundTrip) {
  constexpr double kTolDeg = 1e-9;  // atan2 of rounded matrix entries
  for (const std::array<double, 3> e : {std::array<double, 3>{10, -20, 30}, {-170, 80, 5}, {0, 0, 0}, {45, -89, -120}}) {
    const auto back = euler_deg_from_rotation(rotation_from_euler_deg(e));
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(back[i], e[i], kTolDeg) << i;
  }
  // Gimbal lock: only the product is defined, and it must come back.
  const Eigen::Matrix3d locked = rotation_from_euler_deg({0, 90, 25});
  EXPECT_NEAR((rotation_from_euler_deg(euler_deg_from_rotation(locked)) - locked).norm(), 0, 1e-12);
}

}  // namespace
}  // namespace omnilux
