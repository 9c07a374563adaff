// The map's lamps (pipeline/map/map_lamps.h): a bright blob with triangulated corners
// becomes a plane that owns the blob's pixels; a Delaunay triangle in front of it (a bad
// match) is dropped, one behind it shows the radiance around the blob, and the lamp's
// own triangles cover its pixels on its plane.
#include "pipeline/map/map_lamps.h"

#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Geometry>

namespace omnilux {
namespace {

constexpr int kSize = 256;
constexpr double kLampHeightM = 2.0;
constexpr float kLampRadiance = 1000, kCeilingRadiance = 2;
// The lamp: a square of pixels about the image centre (straight up from C1).
const cv::Rect kLampPixels(118, 118, 20, 20);

struct Scene {
  FisheyeCamera camera{FisheyeIntrinsics::equidistant(kSize, kSize, 180)};
  cv::Mat radiance{kSize, kSize, CV_32FC3, cv::Scalar::all(kCeilingRadiance)};
  cv::Mat mask{kSize, kSize, CV_8UC1, cv::Scalar(255)};
  cv::Mat labels = cv::Mat::zeros(kSize, kSize, CV_32SC1);
  std::vector<Feature> features;
  std::vector<StereoPoint> matches;
  RadianceMap map;

  Scene() {
    radiance(kLampPixels).setTo(cv::Scalar::all(kLampRadiance));
    labels(kLampPixels).setTo(1);
    // Its four corners, triangulated where they are (on the plane z = kLampHeightM).
    for (const auto& px : {Eigen::Vector2d(118, 118), Eigen::Vector2d(137, 118), Eigen::Vector2d(137, 137),
                           Eigen::Vector2d(118, 137)}) {
      Feature f;
      f.pixel = px;
      f.kind = FeatureKind::kBlobCorner;
      f.blob = 1;
      features.push_back(f);
      StereoPoint m;
      m.feature1 = static_cast<int>(features.size()) - 1;
      m.point = on_plane(px, kLampHeightM);
      matches.push_back(m);
    }
    map.fev1 = camera;
    map.fev2 = camera;
  }
  Eigen::Vector3d on_plane(const Eigen::Vector2d& px, double z) const {
    const Ray r = *camera.ray(px);
    return r.at(z / r.direction.z());
  }
  // A stereo triangle at height z whose image spans the lamp's.
  void add_triangle_across(double z) {
    const int base = static_cast<int>(map.vertices.size());
    for (const auto& px : {Eigen::Vector2d(80, 80), Eigen::Vector2d(180, 90), Eigen::Vector2d(120, 190)}) {
      map.vertices.push_back(on_plane(px, z));
    }
    map.triangles.emplace_back(base, base + 1, base + 2);
    map.triangle_source.push_back(TriangleSource::kStereo);
  }
};

TEST(MapLamps, ALampOwnsItsPixelsOnItsPlane) {
  Scene s;
  s.add_triangle_across(1.5);  // in front of the lamp: a bad match's
  s.add_triangle_across(2.5);  // behind it: the ceiling
  MapBuildStats stats;
  add_lamps(s.features, s.matches, s.labels, s.radiance, s.mask, s.map, stats);
  ASSERT_EQ(s.map.lamps.size(), 1u);
  EXPECT_EQ(stats.lamps, 1);
  const MapLamp& lamp = s.map.lamps.front();
  constexpr double kPlaneTol = 1e-9;  // the corners lie exactly in it
  EXPECT_NEAR(lamp.point.z(), kLampHeightM, kPlaneTol);
  EXPECT_NEAR(std::abs(lamp.normal.z()), 1, kPlaneTol);
  EXPECT_LT(lamp.normal.z(), 0) << "facing C1, below it";
  EXPECT_NEAR(lamp.background_rgb[1], kCeilingRadiance, 1e-6);

  // The triangle in front was dropped; the one behind stays, and shows the ceiling
  // where it lies behind the lamp.
  EXPECT_EQ(stats.triangles_before_lamps, 1);
  ASSERT_EQ(std::count(s.map.triangle_source.begin(), s.map.triangle_source.end(), TriangleSource::kStereo), 1);
  EXPECT_NEAR(s.map.vertices[s.map.triangles.front()[0]].z(), 2.5, kPlaneTol);
  const Eigen::Vector3d behind = s.on_plane({128, 128}, 2.5);
  ASSERT_TRUE(s.map.lamp_at(behind));
  s.map.fev1_radiance = s.radiance;
  s.map.fev1_mask = s.mask;
  EXPECT_NEAR((*s.map.surface_radiance(behind, TriangleSource::kStereo))[1], kCeilingRadiance, 1e-6);
  // On the lamp's own triangles, the lamp.
  const Eigen::Vector3d on_lamp = s.on_plane({128, 128}, kLampHeightM);
  EXPECT_NEAR((*s.map.surface_radiance(on_lamp, TriangleSource::kLamp))[1], kLampRadiance, 1e-3);

  // Its triangles cover its pixels (grown by one, the partly covered edge) on its plane.
  double area = 0;
  for (std::size_t t = 0; t < s.map.triangles.size(); ++t) {
    if (s.map.triangle_source[t] != TriangleSource::kLamp) continue;
    const auto& tri = s.map.triangles[t];
    const Eigen::Vector3d& a = s.map.vertices[tri[0]];
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(s.map.vertices[tri[k]].z(), kLampHeightM, 1e-9);
    const Eigen::Vector3d n = (s.map.vertices[tri[1]] - a).cross(s.map.vertices[tri[2]] - a);
    EXPECT_LT(n.z(), 0) << "wound counter-clockwise seen from C1";
    area += 0.5 * n.norm();
  }
  EXPECT_EQ(stats.triangles_lamp, static_cast<int>(std::count(s.map.triangle_source.begin(), s.map.triangle_source.end(),
                                                               TriangleSource::kLamp)));
  const double side = (s.on_plane({137, 128}, kLampHeightM) - s.on_plane({118, 128}, kLampHeightM)).norm() / 19;
  const double pixels = 21.0 * 21.0;  // the blob grown by a pixel, outlined through its edge pixels' centres
  constexpr double kAreaTolRel = 0.1;
  EXPECT_NEAR(area / (pixels * side * side), 1, kAreaTolRel);
}

// A blob whose points lie in no one plane keeps its consistent ones (a bad match among
// its corners); points of two things in one blob (half on one plane, half on another)
// leave it to the mesh.
TEST(MapLamps, PointsThatAreNotCoplanarAreDroppedOrTheLampIs) {
  Scene s;
  s.matches[1].point *= 1.3;  // one corner far behind the rest
  MapBuildStats stats;
  add_lamps(s.features, s.matches, s.labels, s.radiance, s.mask, s.map, stats);
  ASSERT_EQ(s.map.lamps.size(), 1u);
  EXPECT_EQ(s.map.lamps.front().points, 3);
  EXPECT_NEAR(s.map.lamps.front().point.z(), kLampHeightM, 1e-9);

  Scene two;
  // Three more corners of the same blob, on a plane 30 % further.
  for (int k = 0; k < 3; ++k) {
    two.features.push_back(two.features[static_cast<std::size_t>(k)]);
    StereoPoint m = two.matches[static_cast<std::size_t>(k)];
    m.feature1 = static_cast<int>(two.features.size()) - 1;
    m.point = 1.3 * m.point + Eigen::Vector3d(0.01 * k, 0, 0);
    two.matches.push_back(m);
  }
  two.matches.erase(two.matches.begin() + 3);  // three and three
  MapBuildStats none;
  add_lamps(two.features, two.matches, two.labels, two.radiance, two.mask, two.map, none);
  EXPECT_TRUE(two.map.lamps.empty());
  EXPECT_EQ(none.lamps_inconsistent, 1);
}

}  // namespace
}  // namespace omnilux
