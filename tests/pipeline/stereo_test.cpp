#include "pipeline/map/stereo.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include <Eigen/Geometry>

namespace omnilux {
namespace {

constexpr double kExact = 1e-12;  // hand-solved examples in double

Ray ray(Eigen::Vector3d origin, Eigen::Vector3d direction) { return Ray{origin, direction.normalized()}; }

TEST(ClosestApproach, HandSolvedSkewLines) {
  // L1 = t·x, L2 = (3, 1, −2) + s·z: closest at t = 3, s = 2, one apart along y.
  const auto ca = closest_approach(ray({0, 0, 0}, {1, 0, 0}), ray({3, 1, -2}, {0, 0, 1}));
  EXPECT_FALSE(ca.parallel);
  EXPECT_NEAR(ca.t, 3, kExact);
  EXPECT_NEAR(ca.s, 2, kExact);
  EXPECT_NEAR(ca.distance, 1, kExact);
  EXPECT_NEAR((ca.midpoint - Eigen::Vector3d(3, 0.5, 0)).norm(), 0, kExact);
  EXPECT_NEAR(ca.sin2, 1, kExact);
}

TEST(ClosestApproach, ExactlyIntersecting) {
  // L1 along (1, 1, 0)/√2 and L2 = (2, 0, 0) + s·y meet at (2, 2, 0): t = 2√2, s = 2.
  const auto ca = closest_approach(ray({0, 0, 0}, {1, 1, 0}), ray({2, 0, 0}, {0, 1, 0}));
  EXPECT_NEAR(ca.t, 2 * std::sqrt(2.0), kExact);
  EXPECT_NEAR(ca.s, 2, kExact);
  EXPECT_NEAR(ca.distance, 0, kExact);
  EXPECT_NEAR(ca.sin2, 0.5, kExact);
  EXPECT_NEAR((ca.midpoint - Eigen::Vector3d(2, 2, 0)).norm(), 0, kExact);
}

TEST(ClosestApproach, ParallelAndAntiParallelAreFlaggedNotDivided) {
  for (const Eigen::Vector3d& d2 : {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(-1, 0, 0)}) {
    const auto ca = closest_approach(ray({0, 0, 0}, {1, 0, 0}), ray({5, 1, 0}, d2));
    EXPECT_TRUE(ca.parallel);
    EXPECT_TRUE(std::isfinite(ca.t) && std::isfinite(ca.s));
    EXPECT_NEAR(ca.distance, 1, kExact);  // the distance of the lines
  }
  // 1e-10 rad apart: |v1 × v2|² = 1e-20, below the guard.
  const auto ca = closest_approach(ray({0, 0, 0}, {1, 0, 0}), ray({0, 0.1, 0}, {std::cos(1e-10), std::sin(1e-10), 0}));
  EXPECT_TRUE(ca.parallel);
  EXPECT_TRUE(std::isfinite(ca.midpoint.norm()));
}

TEST(ClosestApproach, FarApartSkewLines) {
  const auto ca = closest_approach(ray({0, 0, 0}, {1, 0, 0}), ray({0, 0, 100}, {0, 1, 0}));
  EXPECT_NEAR(ca.t, 0, kExact);
  EXPECT_NEAR(ca.s, 0, kExact);
  EXPECT_NEAR(ca.distance, 100, kExact);
}

// Features of random points on a sphere around two cameras 0.4 m apart.
struct Scene {
  FisheyeCamera cam1{FisheyeIntrinsics::equidistant(1024, 1024, 190), CameraPose::from_config({0.2, 0, 0}, {0, 0, 0})};
  FisheyeCamera cam2{FisheyeIntrinsics::equidistant(1024, 1024, 190), CameraPose::from_config({-0.2, 0, 0}, {0, 0, 0})};
  std::vector<Eigen::Vector3d> truth;
  std::vector<Feature> f1, f2;
};

// Features seen alike from both places: the same unit patch.
Feature feature(const Eigen::Vector2d& pixel, float log_radiance = 0, FeatureKind kind = FeatureKind::kCorner) {
  Feature f{pixel, kind, -1, log_radiance};
  f.patch.fill(0);
  f.patch[0] = 1;
  return f;
}

Scene random_scene(int n, double radius, unsigned seed) {
  Scene s;
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> lr(-2, 2);
  while (static_cast<int>(s.truth.size()) < n) {
    Eigen::Vector3d d(g(rng), g(rng), std::abs(g(rng)) + 0.3);
    const Eigen::Vector3d p = radius * d.normalized();
    const auto p1 = s.cam1.project_world(p);
    const auto p2 = s.cam2.project_world(p);
    if (!p1 || !p2) continue;
    const float l = static_cast<float>(lr(rng));
    s.truth.push_back(p);
    s.f1.push_back(feature(*p1, l));
    s.f2.push_back(feature(*p2, l));
  }
  return s;
}

TEST(MatchAndTriangulate, RecoversSparsePointsExactly) {
  Scene s = random_scene(60, 3.0, 7);
  MapOptions options;
  MapBuildStats stats;
  // Reverse FEV2's order so that indices carry no hint.
  std::reverse(s.f2.begin(), s.f2.end());
  const auto points = match_and_triangulate(s.f1, s.cam1, s.f2, s.cam2, options, stats);
  constexpr double kPointTol = 1e-6;  // exact projections: only the 1e-9 rad round trip
  int correct = 0;
  for (const auto& p : points) {
    const int truth2 = static_cast<int>(s.f2.size()) - 1 - p.feature1;
    if (p.feature2 != truth2) continue;
    ++correct;
    EXPECT_NEAR((p.point - s.truth[p.feature1]).norm(), 0, kPointTol);
    EXPECT_NEAR(p.ray_distance_m, 0, kPointTol);
    EXPECT_GT(p.parallax_rad, 0);
  }
  // Every triangulated point is right, and nearly all points are found (a few sit near
  // the baseline's direction, too parallel to triangulate).
  EXPECT_EQ(correct, static_cast<int>(points.size()));
  EXPECT_GE(correct + stats.rejected_parallel, 55);
  EXPECT_EQ(stats.matched_unique + stats.matched_by_nearest_pixel + stats.matched_by_mutual_best + stats.matched_by_radiance,
            static_cast<int>(points.size()));
}

TEST(MatchAndTriangulate, PointsAlongTheBaselineAreNotTriangulated) {
  Scene s;
  // Far, and near the baseline's direction (x axis): the two rays are parallel within 1°.
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(50, 5, 0.5), Eigen::Vector3d(80, -8, 4), Eigen::Vector3d(200, 0, 30)}) {
    s.truth.push_back(p);
    s.f1.push_back(feature(*s.cam1.project_world(p)));
    s.f2.push_back(feature(*s.cam2.project_world(p)));
  }
  MapOptions options;
  MapBuildStats stats;
  const auto points = match_and_triangulate(s.f1, s.cam1, s.f2, s.cam2, options, stats);
  EXPECT_TRUE(points.empty());
  EXPECT_EQ(stats.rejected_parallel, 3);
}

TEST(MatchAndTriangulate, AmbiguityGoesToTheNearestPixel) {
  Scene s;
  // One FEV1 feature, two FEV2 features on its epipolar curve: the true one (a point at
  // 2 m) and another at 1.2 m on the same FEV1 ray. Both rays meet the FEV1 ray exactly.
  const Eigen::Vector3d c1 = s.cam1.pose().position_m;
  const Eigen::Vector3d dir = Eigen::Vector3d(0.3, 0.4, 1).normalized();
  const Eigen::Vector3d far = c1 + 2.0 * dir, near = c1 + 1.2 * dir;
  s.f1.push_back(feature(*s.cam1.project_world(far)));
  s.f2.push_back(feature(*s.cam2.project_world(near)));
  s.f2.push_back(feature(*s.cam2.project_world(far)));
  MapOptions options;
  MapBuildStats stats;
  const auto points = match_and_triangulate(s.f1, s.cam1, s.f2, s.cam2, options, stats);
  ASSERT_EQ(points.size(), 1u);
  // The far point moves less between the views: it is nearest in pixels.
  EXPECT_EQ(points[0].feature2, 1);
  EXPECT_EQ(points[0].rule, MatchRule::kNearestPixel);
  EXPECT_EQ(stats.matched_by_nearest_pixel, 1);
  EXPECT_EQ(stats.candidate_pairs, 2);
}

TEST(MatchAndTriangulate, ASharedOnlyCandidateGoesToTheMostAlike) {
  // A lamp row along the baseline: every ray of it meets every other's. FEV1 sees A
  // (0.3 px off, as a measured corner is) and C, a point on FEV2's ray through A at
  // another depth whose own FEV2 feature is hidden; FEV2 sees A only. Both FEV1 features
  // have A's FEV2 feature as their only candidate, and C's ray meets it exactly (the
  // closest): it goes to A, whose patch is A's, not to C, whose patch is alike enough
  // to be a candidate but less so.
  Scene s;
  const Eigen::Vector3d a(0.5, 0.8, 2.0);
  const Eigen::Vector3d c2 = s.cam2.pose().position_m;
  const Eigen::Vector3d c = c2 + 0.6 * (a - c2);
  Feature fa1 = feature(*s.cam1.project_world(a) + Eigen::Vector2d(0, 0.3));
  Feature fc1 = feature(*s.cam1.project_world(c));
  fc1.patch[0] = 0.7f;
  fc1.patch[1] = std::sqrt(1 - 0.7f * 0.7f);
  s.f1 = {fc1, fa1};
  s.f2 = {feature(*s.cam2.project_world(a))};
  MapOptions options;
  MapBuildStats stats;
  const auto points = match_and_triangulate(s.f1, s.cam1, s.f2, s.cam2, options, stats);
  ASSERT_EQ(points.size(), 1u);
  EXPECT_EQ(points[0].feature1, 1);
  // 0.3 px of the 1024² fisheye at 2 m: a few millimetres.
  constexpr double kNearAPointM = 0.01;
  EXPECT_LT((points[0].point - a).norm(), kNearAPointM);
  EXPECT_EQ(stats.rejected_ambiguous, 1);
}

TEST(MatchAndTriangulate, KindsAndRadiancesGateCandidates) {
  Scene s = random_scene(1, 2.0, 3);
  MapOptions options;
  MapBuildStats stats;
  s.f2[0].kind = FeatureKind::kBlobCentroid;
  EXPECT_TRUE(match_and_triangulate(s.f1, s.cam1, s.f2, s.cam2, options, stats).empty());
  s.f2[0].kind = FeatureKind::kBlobCorner;  // a lamp's corner is never a plain corner
  EXPECT_TRUE(match_and_triangulate(s.f1, s.cam1, s.f2, s.cam2, options, stats).empty());
  s.f1[0].kind = FeatureKind::kBlobCorner;
  EXPECT_EQ(match_and_triangulate(s.f1, s.cam1, s.f2, s.cam2, options, stats).size(), 1u);
  s.f2[0].log_radiance = s.f1[0].log_radiance + 3;  // 20 times brighter: not the same surface
  EXPECT_TRUE(match_and_triangulate(s.f1, s.cam1, s.f2, s.cam2, options, stats).empty());
  s.f2[0].log_radiance = s.f1[0].log_radiance + 0.1f;
  EXPECT_EQ(match_and_triangulate(s.f1, s.cam1, s.f2, s.cam2, options, stats).size(), 1u);
  s.f2[0].patch[0] = -1;  // the same brightness, the opposite pattern (a checker's other phase)
  EXPECT_TRUE(match_and_triangulate(s.f1, s.cam1, s.f2, s.cam2, options, stats).empty());
}

TEST(MatchAndTriangulate, EmptyInputs) {
  Scene s;
  MapOptions options;
  MapBuildStats stats;
  EXPECT_TRUE(match_and_triangulate({}, s.cam1, {}, s.cam2, options, stats).empty());
  EXPECT_EQ(stats.candidate_pairs, 0);
}

}  // namespace
}  // namespace omnilux
