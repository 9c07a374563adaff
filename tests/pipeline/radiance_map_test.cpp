#include "pipeline/map/radiance_map.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/error.h"

namespace omnilux {
namespace {

constexpr float kSampleTol = 1e-5f;  // bilinear weights in double, values stored as float

RadianceMap small_map() {
  RadianceMap map;
  FisheyeIntrinsics in;
  in.width = 64;
  in.height = 64;
  in.cx = 32;
  in.cy = 32;
  in.f_px = 20;
  map.fev1.emplace(in, CameraPose::from_config({0.5, 0, 0}, {0, 0, 0}));
  map.fev2.emplace(in, CameraPose::from_config({-0.5, 0, 0}, {0, 0, 0}));
  map.fev1_radiance.create(64, 64, CV_32FC3);
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) map.fev1_radiance.at<cv::Vec3f>(y, x) = cv::Vec3f(float(y), float(x), 1.0f);  // B=y, G=x, R=1
  }
  map.fev1_mask = cv::Mat(64, 64, CV_8U, cv::Scalar(255));
  return map;
}

TEST(RadianceMap, EnvironmentLookupIsFev1InThatDirection) {
  RadianceMap map = small_map();
  // Straight up from C1: the image centre (32, 32).
  auto v = map.environment_radiance({0, 0, 1});
  ASSERT_TRUE(v);
  EXPECT_NEAR((*v - Eigen::Vector3f(1, 32, 32)).norm(), 0, kSampleTol);
  // 0.5 rad towards +x: 10 px right of the centre, x = 42.
  v = map.environment_radiance({std::sin(0.5), 0, std::cos(0.5)});
  ASSERT_TRUE(v);
  EXPECT_NEAR((*v)[1], 42.0f, kSampleTol);
  // The texture of a point is the lookup from C1, not from the origin.
  v = map.radiance_at({0.5, 0, 3});
  ASSERT_TRUE(v);
  EXPECT_NEAR((*v)[1], 32.0f, kSampleTol);
}

TEST(RadianceMap, MaskedAndOutsideDirectionsHaveNoRadiance) {
  RadianceMap map = small_map();
  map.fev1_mask.setTo(0);
  EXPECT_FALSE(map.environment_radiance({0, 0, 1}));
  map = small_map();
  EXPECT_FALSE(map.environment_radiance({0, 0, -1}));  // straight down: no azimuth
  // Half the neighbours masked: the valid ones carry the sample.
  map.fev1_mask.at<uchar>(32, 33) = 0;
  const auto v = sample_rgb(map.fev1_radiance, map.fev1_mask, {32.5, 32.0});
  ASSERT_TRUE(v);
  EXPECT_NEAR((*v)[1], 32.0f, kSampleTol);
}

TEST(RadianceMap, BelowTheHorizonIsTheColumnFev1LastSaw) {
  RadianceMap map = small_map();
  // FEV1's image circle ends 30 px from the centre (1.5 rad off the axis, just above
  // the horizon); inside it the radiance depends on the azimuth only, and the outer
  // 2 px are the rim, part lit.
  constexpr double kCircle = 30, kRim = 2;
  auto wall = [](double azimuth) { return 1.0 + 0.5 * std::cos(azimuth); };
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) {
      const double r = std::hypot(x - 32.0, y - 32.0);
      const double v = wall(std::atan2(y - 32.0, x - 32.0)) * (r > kCircle - kRim ? 0.3 : 1.0);
      map.fev1_radiance.at<cv::Vec3f>(y, x) = cv::Vec3f::all(static_cast<float>(v));
      map.fev1_mask.at<std::uint8_t>(y, x) = r <= kCircle ? 255 : 0;
    }
  }
  const Eigen::Vector3d c1 = map.fev1->pose().position_m;
  for (const double azimuth : {0.3, 2.0, -2.5}) {
    // 2 m away, 0.5 rad below the horizon: no pixel of FEV1 sees it.
    const double theta = std::numbers::pi / 2 + 0.5;
    const Eigen::Vector3d point =
        c1 + 2.0 * Eigen::Vector3d(std::sin(theta) * std::cos(azimuth), std::sin(theta) * std::sin(azimuth), std::cos(theta));
    EXPECT_FALSE(map.radiance_at(point));
    const auto v = map.horizon_radiance(point);
    ASSERT_TRUE(v) << azimuth;
    // The wall's radiance in that column, not the rim's: the bilinear sample 3-5 px
    // inside the rim moves the azimuth by at most 2 % of the wall's swing.
    constexpr double kColumnTol = 0.02;
    EXPECT_NEAR((*v)[0], wall(azimuth), kColumnTol) << azimuth;
  }
  // Without FEV1's image there is nothing to extend.
  map.fev1_radiance.release();
  EXPECT_FALSE(map.horizon_radiance(c1 - Eigen::Vector3d(0.01, 0, 2)));
}

TEST(RadianceMap, ScalingTheClippedPixelsTouchesThemAlone) {
  RadianceMap map = small_map();
  const cv::Mat shared = map.fev1_radiance;  // as the capture holds it
  const cv::Mat before = shared.clone();
  map.fev1_clipped = cv::Mat::zeros(64, 64, CV_8UC1);
  map.fev1_clipped(cv::Rect(30, 30, 4, 4)).setTo(255);
  // A vertex straight above C1 is seen at the image centre, in the clipped square.
  map.vertices = {{0.5, 0, 2}, {0.5, 2, 0.1}};
  map.vertex_radiance_rgb = {{1, 2, 3}, {1, 2, 3}};
  scale_clipped_radiance(map, {2, 3, 4});  // R, G, B
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) {
      const cv::Vec3f b = before.at<cv::Vec3f>(y, x), v = map.fev1_radiance.at<cv::Vec3f>(y, x);
      const cv::Vec3f expected = map.fev1_clipped.at<std::uint8_t>(y, x) ? cv::Vec3f(4 * b[0], 3 * b[1], 2 * b[2]) : b;
      ASSERT_EQ(v, expected) << x << ", " << y;
    }
  }
  EXPECT_EQ(cv::norm(shared, before, cv::NORM_INF), 0);  // the capture's image is left alone
  EXPECT_EQ(map.vertex_radiance_rgb[0], Eigen::Vector3f(2, 6, 12));
  EXPECT_EQ(map.vertex_radiance_rgb[1], Eigen::Vector3f(1, 2, 3));
  EXPECT_EQ(map.stats.clipped_flux_factor, (std::array<double, 3>{2, 3, 4}));
  EXPECT_NO_THROW(map.check_consistent());
}

TEST(RadianceMap, ConsistencyCheckNamesTheField) {
  RadianceMap map = small_map();
  map.vertices = {{0, 0, 1}, {1, 0, 1}, {0, 1, 1}};
  map.vertex_radiance_rgb.assign(3, Eigen::Vector3f::Zero());
  map.triangles = {{0, 1, 3}};
  map.triangle_confidence = {1};
  map.triangle_source = {TriangleSource::kStereo};
  try {
    map.check_consistent();
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("triangles[0]"), std::string::npos);
  }
  map.triangles = {{0, 1, 2}};
  EXPECT_NO_THROW(map.check_consistent());
}

}  // namespace
}  // namespace omnilux
