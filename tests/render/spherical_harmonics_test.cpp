#include "render/spherical_harmonics.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "render/geodesic_dome.h"

namespace omnilux {
namespace {

// R&H print their constants to six digits: their relative rounding is below 1e-6, and
// the basis constants' likewise.
constexpr double kConstantRounding = 2e-6;

TEST(Sh9, ConstantEnvironmentGivesPiEverywhere) {
  const GeodesicDome dome(16);
  Sh9 sh;
  const Eigen::Vector3d radiance(1.0, 2.0, 0.5);
  for (std::size_t i = 0; i < dome.size(); ++i) sh.accumulate(dome.directions()[i], radiance, dome.solid_angles()[i]);
  // L00 = c·√(4π) (Y00 = 1/√(4π)); every other coefficient vanishes by symmetry, to the
  // dome's quadrature error (the icosahedral dome integrates bands 1 and 2 exactly
  // for symmetric reasons, so only rounding is left).
  EXPECT_NEAR(sh.coefficients[0].x(), std::sqrt(4 * std::numbers::pi), 1e-5);
  for (int k = 1; k < 9; ++k) EXPECT_NEAR(sh.coefficients[k].norm(), 0.0, 1e-9) << kSh9Names[k];
  for (const Eigen::Vector3d& n : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.6, -0.8, 0)}) {
    const Eigen::Vector3d e = sh.irradiance(n);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(e[c] / (std::numbers::pi * radiance[c]), 1.0, 1e-5);
  }
}

TEST(Sh9, SingleDirectionMatchesTheBandLimitedClosedForm) {
  // A point source of power Φ in direction d0: L_lm = Φ·Y_lm(d0), and the irradiance of
  // its bands 0-2 is Φ·(1/4 + cos γ / 2 + 5/16·P2(cos γ)) (addition theorem with
  // R&H's Â0 = π, Â1 = 2π/3, Â2 = π/4), γ the angle between n and d0.
  const Eigen::Vector3d d0 = Eigen::Vector3d(0.2, -0.5, 0.7).normalized();
  const double power = 3.0;
  Sh9 sh;
  sh.accumulate(d0, Eigen::Vector3d::Constant(1.0), power);
  for (const Eigen::Vector3d& n_raw : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 1, 0), Eigen::Vector3d(-0.2, 0.5, -0.7),
                                       Eigen::Vector3d(0.2, -0.5, 0.7)}) {
    const Eigen::Vector3d n = n_raw.normalized();
    const double c = n.dot(d0);
    const double expected = power * (0.25 + c / 2 + 5.0 / 16 * (3 * c * c - 1) / 2);
    EXPECT_NEAR(sh.irradiance(n).x(), expected, kConstantRounding * 10 * power) << n.transpose();
  }
}

TEST(Sh9, BandNormsAreRotationInvariant) {
  Sh9 a, b;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const std::array<Eigen::Vector3d, 3> dirs = {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 0),
                                                Eigen::Vector3d(0.3, 0.4, -0.5).normalized()};
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    a.accumulate(dirs[i], Eigen::Vector3d::Constant(1.0 + i), 0.1);
    b.accumulate(R * dirs[i], Eigen::Vector3d::Constant(1.0 + i), 0.1);
  }
  for (int l = 0; l < 3; ++l) EXPECT_NEAR(a.band_norms()[l].x(), b.band_norms()[l].x(), 1e-5) << l;
}

}  // namespace
}  // namespace omnilux
