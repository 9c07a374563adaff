#include "render/map_radiance_field.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>

#include "pipeline/map/map_builder.h"
#include "sim/synthetic/map_synthetic.h"

namespace omnilux {
namespace {

TEST(MapRadianceField, TheBandBelowFev1sHorizonIsItsLastViewOfTheColumn) {
  const SyntheticRoom room;
  const FisheyeCamera cam1(FisheyeIntrinsics::equidistant(512, 512, 185), CameraPose::from_config({0.25, 0.05, 0}, {0, 0, 0}));
  const FisheyeCamera cam2(FisheyeIntrinsics::equidistant(512, 512, 185), CameraPose::from_config({-0.25, -0.05, 0}, {0, 0, 0}));
  const LensFalloff falloff = LensFalloff::sato1999();
  MapOptions options;
  options.feature_count = 600;
  const RadianceMap map = build_radiance_map({room.render(cam1, falloff, 0.0, 1), cam1}, {room.render(cam2, falloff, 0.0, 2), cam2},
                                             options, falloff);
  const MapRadianceField field(map);
  // Rays from C1 0.2 rad below its horizon (FEV1 sees 0.04 rad below it) all round.
  constexpr int kRays = 360;
  std::vector<Ray> rays;
  for (int k = 0; k < kRays; ++k) {
    const double azimuth = 2 * std::numbers::pi * k / kRays, elevation = -0.2;
    rays.push_back(Ray{cam1.pose().position_m, Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                                                               std::cos(elevation) * std::sin(azimuth), std::sin(elevation))});
  }
  std::vector<FieldHit> hits(rays.size());
  std::vector<Eigen::Vector3f> radiance(rays.size());
  field.trace(rays, hits, radiance);
  std::vector<double> errors;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const FieldHit& h = hits[i];
    if (h.distant() || map.triangle_source[h.primitive] != TriangleSource::kBand) continue;
    const Eigen::Vector3d p = h.point.cast<double>();
    ASSERT_FALSE(map.radiance_at(p));
    const auto column = map.horizon_radiance(p);
    ASSERT_TRUE(column);
    errors.push_back(std::abs(radiance[i].y() / column->y() - 1));
  }
  ASSERT_GT(errors.size(), kRays / 2u);  // most of the way round the band is below the horizon
  std::sort(errors.begin(), errors.end());
  // The field tabulates the columns in 1024 azimuth bins (0.35° wide): the same pixels
  // but where a bin's centre and the ray fall on either side of one of the room's
  // checker edges (a step of tens of per cent), which a tenth of the rays at most do.
  constexpr double kMedianTol = 1e-3, kAcrossAnEdge = 0.05, kEdgeFraction = 0.1;
  EXPECT_LT(errors[errors.size() / 2], kMedianTol);
  const auto off = std::count_if(errors.begin(), errors.end(), [&](double e) { return e > kAcrossAnEdge; });
  EXPECT_LT(static_cast<double>(off), kEdgeFraction * static_cast<double>(errors.size()));
}

}  // namespace
}  // namespace omnilux
