#include "render/torrance_sparrow.h"

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "render/geodesic_dome.h"

namespace omnilux {
namespace {

// Directional albedo integrated over a ν = 64 dome (40962 nodes, spacing ~0.017 rad):
// the quadrature error of a lobe with σ >= 0.1 is well under 1%.
constexpr double kAlbedoTolerance = 0.01;

// ∫ weight(n, v, l) cos θr dω_v / cos θi over the view hemisphere: the fraction of the
// light from l that the surface reflects.
Eigen::Vector3d directional_albedo(const TorranceSparrow& model, const Eigen::Vector3d& n, const Eigen::Vector3d& l,
                                   const GeodesicDome& dome) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < dome.size(); ++i) {
    const Eigen::Vector3d& v = dome.directions()[i];
    if (v.dot(n) <= 0) continue;
    sum += model.weight(n, v, l) * v.dot(n) * dome.solid_angles()[i];
  }
  return sum / n.dot(l);
}

TEST(TorranceSparrow, AlbedoAtNormalIncidenceIsKdPlusKs) {
  const GeodesicDome dome(64);
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  for (double sigma : {0.1, 0.25, 0.5}) {
    const Material m{.kd = {0.3, 0.2, 0.1}, .ks = {0.5, 0.6, 0.7}, .sigma = sigma};
    const Eigen::Vector3d albedo = directional_albedo(TorranceSparrow(m), n, n, dome);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(albedo[c], m.kd[c] + m.ks[c], kAlbedoTolerance) << "sigma " << sigma;
  }
}

TEST(TorranceSparrow, LambertianPartIsKdOverPiTimesCos) {
  const TorranceSparrow model(matte_material());
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d l = Eigen::Vector3d(0.3, 0.4, 0.8).normalized();
  const Eigen::Vector3d v = Eigen::Vector3d(-0.5, 0.1, 0.6).normalized();
  EXPECT_NEAR(model.weight(n, v, l).x(), 0.8 * l.z() / std::numbers::pi, 1e-12);
}

TEST(TorranceSparrow, SpecularPeaksAtTheMirrorDirection) {
  const TorranceSparrow model(shiny_metal_material());
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d v = Eigen::Vector3d(0.5, 0, std::sqrt(0.75));
  const Eigen::Vector3d mirror(-0.5, 0, std::sqrt(0.75));
  const double peak = model.specular_factor(n, v, mirror);
  EXPECT_NEAR(peak, model.lobe_normalisation() / v.z(), 1e-9 * peak);
  // Off the mirror direction by δ in light space, γ = δ/2 to first order.
  const double delta = 0.05;
  const Eigen::Vector3d off(-std::sin(0.5236 + delta), 0, std::cos(0.5236 + delta));
  EXPECT_LT(model.specular_factor(n, v, off), peak);
  EXPECT_NEAR(model.specular_factor(n, v, off) / peak, std::exp(-(delta / 2) * (delta / 2) / (2 * 0.05 * 0.05)), 0.02);
}

TEST(TorranceSparrow, GrazingViewIsGuarded) {
  const TorranceSparrow model(rough_metal_material());
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d l = Eigen::Vector3d(-1, 0, 1e-9).normalized();
  // View 1e-9 rad above the horizon: the unguarded 1/cos θr would be 1e9.
  const Eigen::Vector3d v = Eigen::Vector3d(1, 0, 1e-9).normalized();
  const double s = model.specular_factor(n, v, l);
  EXPECT_TRUE(std::isfinite(s));
  EXPECT_LE(s, model.lobe_normalisation() / kMinCosViewAngle * (1 + 1e-12));
  EXPECT_GT(s, 0);
}

TEST(TorranceSparrow, NothingFromBelowOrTowardsBelow) {
  const TorranceSparrow model(rough_metal_material());
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  EXPECT_EQ(model.weight(n, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, -1)), Eigen::Vector3d::Zero());
  EXPECT_EQ(model.weight(n, Eigen::Vector3d(0, 0.6, -0.8), Eigen::Vector3d(0, 0, 1)), Eigen::Vector3d::Zero());
}

TEST(TorranceSparrow, PaperMaterialsAreValid) {
  for (const Material& m : {shiny_metal_material(), rough_metal_material(), matte_material()}) {
    ObjectOptions o;
    o.name = "test";
    o.material = m;
    EXPECT_TRUE(o.validate().empty());
  }
  EXPECT_LT(shiny_metal_material().sigma, rough_metal_material().sigma);
  EXPECT_EQ(matte_material().ks, (std::array<double, 3>{0, 0, 0}));
}

TEST(TorranceSparrow, LobeRadiusContainsTheLobe) {
  const TorranceSparrow model(shiny_metal_material());
  const double radius = model.lobe_radius_rad(1e-3);
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d l(std::sin(radius), 0, std::cos(radius));  // v = n: mirror is n
  EXPECT_NEAR(model.specular_factor(n, n, l) / model.specular_factor(n, n, n), 1e-3, 2e-4);
}

}  // namespace
}  // namespace omnilux
