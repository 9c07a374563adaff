// The stereo mesh across an occlusion edge: a near thing's points are not joined to the
// far ones around them in FEV1's image.
#include "pipeline/map/mesh.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

namespace omnilux {
namespace {

TEST(Mesh, NoStereoTriangleAcrossAnOcclusionEdge) {
  const FisheyeCamera cam(FisheyeIntrinsics::equidistant(512, 512, 185), CameraPose::from_config({0, 0, 0}, {0, 0, 0}));
  const Eigen::Vector3d c1 = cam.pose().position_m;
  std::vector<Eigen::Vector3d> world;
  // A ceiling 2.5 m up in rings, and a small box top 0.4 m up off to one side.
  for (int ring = 1; ring <= 3; ++ring) {
    for (int k = 0; k < 12; ++k) {
      const double a = 2 * std::numbers::pi * (k + 0.5 * ring) / 12, r = 0.9 * ring;
      world.emplace_back(r * std::cos(a), r * std::sin(a), 2.5);
    }
  }
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.30, 0.10, 0.4), Eigen::Vector3d(0.36, 0.10, 0.4),
                                   Eigen::Vector3d(0.33, 0.16, 0.4), Eigen::Vector3d(0.36, 0.16, 0.4)}) {
    world.push_back(p);
  }
  std::vector<StereoPoint> points;
  std::vector<Feature> features;
  for (const auto& p : world) {
    StereoPoint s;
    s.feature1 = static_cast<int>(features.size());
    s.point = p;
    points.push_back(s);
    features.push_back(Feature{*cam.project_world(p), FeatureKind::kCorner});
  }
  MapOptions options;
  RadianceMap map;
  MapBuildStats stats;
  build_mesh(points, features, cam, options, map, stats);
  EXPECT_GT(stats.triangles_occlusion_edge, 0);
  int box_triangles = 0;
  for (std::size_t t = 0; t < map.triangles.size(); ++t) {
    if (map.triangle_source[t] != TriangleSource::kStereo) continue;
    double lo = 1e9, hi = 0;
    for (int k = 0; k < 3; ++k) {
      const double d = (map.vertices[map.triangles[t][k]] - c1).norm();
      lo = std::min(lo, d), hi = std::max(hi, d);
    }
    EXPECT_LE(hi, kOcclusionEdgeRatio * lo) << t;
    box_triangles += hi < 1.0;
  }
  // The box's own surface stays.
  EXPECT_GT(box_triangles, 0);
}

}  // namespace
}  // namespace omnilux
