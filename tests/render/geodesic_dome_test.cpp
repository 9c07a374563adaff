#include "render/geodesic_dome.h"

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "core/error.h"

namespace omnilux {
namespace {

// The weights are a partition of the sphere: only rounding separates their sum from 4π.
constexpr double kSumTolerance = 1e-9;
// Great-circle subdivision keeps the nodes nearly even; what is left is the icosahedron's
// own non-uniformity (cells at its 12 vertices are pentagons). Measured for ν <= 64 the
// ratios grow with ν towards a limit: longest/shortest edge 1.1755, largest/smallest
// cell 1.339 (a flat grid projected from the centre reaches 1.47 and 2.35). The bounds
// are that limit plus a small margin.
constexpr double kSpacingRatioBound = 1.18;
constexpr double kSolidAngleSpreadBound = 1.35;

TEST(GeodesicDome, NodeCountIsTenNuSquaredPlusTwo) {
  for (int nu : {1, 2, 3, 4, 5, 8, 14, 32}) {
    const GeodesicDome dome(nu);
    EXPECT_EQ(dome.size(), 10u * nu * nu + 2) << "nu = " << nu;
    EXPECT_EQ(dome.triangles().size(), 20u * nu * nu) << "nu = " << nu;
  }
}

TEST(GeodesicDome, WeightsSumToFourPiAndSpacingIsUniform) {
  for (int nu : {1, 2, 3, 4, 6, 8, 10, 14, 16, 32, 64}) {
    const GeodesicDome dome(nu);
    double sum = 0;
    for (double w : dome.solid_angles()) {
      EXPECT_GT(w, 0);
      sum += w;
    }
    EXPECT_NEAR(sum, 4 * std::numbers::pi, kSumTolerance) << "nu = " << nu;
    EXPECT_LE(dome.spacing_ratio(), kSpacingRatioBound) << "nu = " << nu;
    EXPECT_LE(dome.solid_angle_spread(), kSolidAngleSpreadBound) << "nu = " << nu;
    // Spacing shrinks as 1/ν: the icosahedron's edge (1.107 rad) over ν, give or take
    // the projection's stretch.
    EXPECT_NEAR(dome.mean_spacing_rad() * nu, 1.107, 0.11) << "nu = " << nu;
  }
}

TEST(GeodesicDome, NodesAreUnitAndDistinct) {
  const GeodesicDome dome(6);
  for (std::size_t i = 0; i < dome.size(); ++i) {
    EXPECT_NEAR(dome.directions()[i].norm(), 1.0, 1e-12);
    for (std::size_t j = i + 1; j < dome.size(); ++j) {
      EXPECT_GT((dome.directions()[i] - dome.directions()[j]).norm(), 1e-3) << i << " " << j;
    }
  }
}

TEST(GeodesicDome, TrianglesFaceOutwards) {
  const GeodesicDome dome(5);
  for (const auto& t : dome.triangles()) {
    const auto& a = dome.directions()[t[0]];
    const auto& b = dome.directions()[t[1]];
    const auto& c = dome.directions()[t[2]];
    EXPECT_GT((b - a).cross(c - a).dot(a + b + c), 0);
  }
}

TEST(GeodesicDome, HemisphereSelectsTheNodesAboveTheNormal) {
  const GeodesicDome dome(14);
  for (const Eigen::Vector3d& n : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 2, -0.5), Eigen::Vector3d(-3, 0, 0)}) {
    const auto nodes = dome.hemisphere(n);
    std::vector<bool> in(dome.size(), false);
    for (auto i : nodes) in[i] = true;
    double omega = 0, projected = 0, horizon_band = 0;
    for (std::size_t i = 0; i < dome.size(); ++i) {
      EXPECT_EQ(in[i], dome.directions()[i].dot(n) > 0);
      if (std::abs(dome.directions()[i].dot(n.normalized())) < dome.mean_spacing_rad()) {
        horizon_band += dome.solid_angles()[i];
      }
      if (in[i]) {
        omega += dome.solid_angles()[i];
        projected += dome.solid_angles()[i] * dome.directions()[i].dot(n.normalized());
      }
    }
    // Half the sphere, up to the cells that straddle the horizon (those of the nodes
    // within a spacing of it bound the error); the cosine-weighted sum (the irradiance
    // of a unit uniform sky) is π, with cells at the horizon weighing almost nothing.
    EXPECT_NEAR(omega, 2 * std::numbers::pi, horizon_band / 2);
    EXPECT_NEAR(projected, std::numbers::pi, 0.01);
  }
}

TEST(GeodesicDome, RejectsFrequencyBelowOne) {
  EXPECT_THROW(GeodesicDome(0), Error);
  EXPECT_THROW(GeodesicDome(-3), Error);
}

TEST(SphericalTriangleArea, OctantIsHalfPi) {
  EXPECT_NEAR(spherical_triangle_area(Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ()),
              std::numbers::pi / 2, 1e-12);
}

}  // namespace
}  // namespace omnilux
