#include "pipeline/map/fisheye_camera.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include <Eigen/Geometry>

#include "core/error.h"

namespace omnilux {
namespace {

constexpr double kPi = std::numbers::pi;
// Hand-computed pixel values are written to 1e-9 px; double arithmetic is far better.
constexpr double kPixelTol = 1e-9;
// The round trip the model promises over its whole field.
constexpr double kRoundTripRad = 1e-9;

double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));  // accurate for tiny angles, unlike acos
}

FisheyeIntrinsics ideal() {
  FisheyeIntrinsics in;
  in.width = 1024;
  in.height = 1024;
  in.f_px = 320;
  in.cx = 511.5;
  in.cy = 511.5;
  return in;
}

TEST(FisheyeCamera, EquidistantAgainstHandValues) {
  const FisheyeCamera cam(ideal());
  // On the axis: the image centre.
  auto p = cam.project({0, 0, 2});
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x(), 511.5, kPixelTol);
  EXPECT_NEAR(p->y(), 511.5, kPixelTol);
  // 45° towards +x: r = 320·π/4 = 251.327412287.
  p = cam.project({1, 0, 1});
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x(), 511.5 + 251.327412287183, kPixelTol);
  EXPECT_NEAR(p->y(), 511.5, kPixelTol);
  // 90° towards +y: r = 320·π/2 = 502.654824574.
  p = cam.project({0, 3, 0});
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x(), 511.5, kPixelTol);
  EXPECT_NEAR(p->y(), 511.5 + 502.654824574367, kPixelTol);
  // 135° (behind the image plane) towards -y: r = 320·3π/4 = 753.982236862.
  p = cam.project({0, -1, -1});
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->y(), 511.5 - 753.982236861550, kPixelTol);
  // 60° at azimuth 45°: r = 320·π/3 = 335.103216383, split equally over x and y.
  p = cam.project({std::sin(kPi / 3) / std::sqrt(2.0), std::sin(kPi / 3) / std::sqrt(2.0), std::cos(kPi / 3)});
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x(), 511.5 + 335.103216382911 / std::sqrt(2.0), kPixelTol);
  EXPECT_NEAR(p->y(), 511.5 + 335.103216382911 / std::sqrt(2.0), kPixelTol);
}

TEST(FisheyeCamera, UnprojectAgainstHandValues) {
  const FisheyeCamera cam(ideal());
  // 160 px right of the centre: θ = 0.5 rad → (sin 0.5, 0, cos 0.5).
  auto d = cam.unproject({511.5 + 160, 511.5});
  ASSERT_TRUE(d);
  EXPECT_NEAR(d->x(), 0.479425538604203, kRoundTripRad);
  EXPECT_NEAR(d->y(), 0, kRoundTripRad);
  EXPECT_NEAR(d->z(), 0.877582561890373, kRoundTripRad);
  EXPECT_NEAR(d->norm(), 1.0, kRoundTripRad);
  // The centre looks along the axis.
  d = cam.unproject({511.5, 511.5});
  ASSERT_TRUE(d);
  EXPECT_NEAR(angle_between(*d, {0, 0, 1}), 0, kRoundTripRad);
}

TEST(FisheyeCamera, DistortionAgainstHandValues) {
  FisheyeIntrinsics in = ideal();
  in.distortion = {0.1};
  const FisheyeCamera cam(in);
  // θ = 0.5: θ_d = 0.5·(1 + 0.1·0.25) = 0.5125, r = 164 px.
  EXPECT_NEAR(cam.distort(0.5), 0.5125, 1e-15);
  const auto p = cam.project({std::sin(0.5), 0, std::cos(0.5)});
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x(), 511.5 + 164.0, kPixelTol);
  const auto theta = cam.undistort(0.5125);
  ASSERT_TRUE(theta);
  EXPECT_NEAR(*theta, 0.5, kRoundTripRad);
}

// Round trip project ∘ unproject over the whole field, for an ideal lens and for
// distortions that bend either way, past 90°.
TEST(FisheyeCamera, RoundTripOverTheWholeField) {
  const std::vector<std::vector<double>> distortions = {{}, {0.05}, {-0.04, 0.002}, {0.02, -0.01, 0.001}};
  for (const auto& k : distortions) {
    FisheyeIntrinsics in = ideal();
    in.distortion = k;
    const FisheyeCamera cam(in);
    const double theta_max = std::min(cam.theta_valid_max(), kPi - 1e-6);
    double worst = 0;
    for (int i = 0; i <= 200; ++i) {
      const double theta = theta_max * i / 200;
      for (int j = 0; j < 36; ++j) {
        const double phi = 2 * kPi * j / 36 + 0.01;
        const Eigen::Vector3d d(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
        const auto p = cam.project(d);
        ASSERT_TRUE(p) << "theta " << theta;
        const auto back = cam.unproject(*p);
        ASSERT_TRUE(back) << "theta " << theta;
        worst = std::max(worst, angle_between(d, *back));
      }
    }
    EXPECT_LT(worst, kRoundTripRad) << "distortion terms " << k.size();
  }
}

TEST(FisheyeCamera, ValidFieldEndsWhereTheDistortionFolds) {
  FisheyeIntrinsics in = ideal();
  // θ_d = θ - 0.2·θ³: slope 1 - 0.6·θ² vanishes at θ = sqrt(1/0.6) = 1.290994449 rad.
  in.distortion = {-0.2};
  const FisheyeCamera cam(in);
  EXPECT_NEAR(cam.theta_valid_max(), 1.290994448735806, 1e-9);
  // Beyond the fold: neither projected nor unprojected (a radius would have two angles).
  EXPECT_FALSE(cam.project({std::sin(1.4), 0, std::cos(1.4)}));
  const double r_fold = in.f_px * cam.distort(cam.theta_valid_max());
  EXPECT_FALSE(cam.unproject({in.cx + r_fold + 1, in.cy}));
  EXPECT_TRUE(cam.unproject({in.cx + r_fold - 1, in.cy}));
  // An ideal lens holds up to straight behind.
  EXPECT_DOUBLE_EQ(FisheyeCamera(ideal()).theta_valid_max(), kPi);
}

TEST(FisheyeCamera, DegenerateDirections) {
  const FisheyeCamera cam(ideal());
  EXPECT_FALSE(cam.project({0, 0, 0}));   // no direction
  EXPECT_FALSE(cam.project({0, 0, -1}));  // straight behind: no azimuth
  EXPECT_FALSE(cam.undistort(-0.1));
}

TEST(FisheyeCamera, RejectsBadIntrinsics) {
  FisheyeIntrinsics in = ideal();
  in.f_px = 0;
  EXPECT_THROW(FisheyeCamera{in}, Error);
  in = ideal();
  in.distortion = {std::nan("")};
  EXPECT_FALSE(in.validate().empty());
}

TEST(FisheyeCamera, EquidistantFactoryFitsTheImageCircle) {
  const auto in = FisheyeIntrinsics::equidistant(800, 600, 180);
  EXPECT_DOUBLE_EQ(in.cx, 399.5);
  EXPECT_DOUBLE_EQ(in.cy, 299.5);
  EXPECT_NEAR(in.f_px * kPi / 2, 300.0, 1e-12);  // 90° lands on the shorter half side
}

TEST(FisheyeCamera, WorldPoseFollowsTheConfigConvention) {
  // Zero rotation: the optical axis is world +z, image x along world +x.
  FisheyeCamera cam(ideal(), CameraPose::from_config({0.1, -0.2, 0.0}, {0, 0, 0}));
  auto p = cam.project_world({0.1, -0.2, 5.0});
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x(), 511.5, kPixelTol);
  EXPECT_NEAR(p->y(), 511.5, kPixelTol);
  p = cam.project_world({1.1, -0.2, 1.0});  // 45° towards world +x → image +x
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x(), 511.5 + 251.327412287183, kPixelTol);
  EXPECT_NEAR(p->y(), 511.5, kPixelTol);
  // Rotated 90° about z: camera +x is world +y, so world +y shows at image +x.
  cam.set_pose(CameraPose::from_config({0, 0, 0}, {0, 0, 90}));
  p = cam.project_world({0, 1, 1});
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x(), 511.5 + 251.327412287183, 1e-6);
  EXPECT_NEAR(p->y(), 511.5, 1e-6);
  // The world ray of a pixel starts at the centre and points back at the point.
  cam.set_pose(CameraPose::from_config({0.3, 0.2, 0.1}, {10, -20, 30}));
  const Eigen::Vector3d point(1.0, -0.5, 2.0);
  p = cam.project_world(point);
  ASSERT_TRUE(p);
  const auto r = cam.ray(*p);
  ASSERT_TRUE(r);
  EXPECT_NEAR((r->origin - Eigen::Vector3d(0.3, 0.2, 0.1)).norm(), 0, 1e-15);
  EXPECT_LT(angle_between(r->direction, point - r->origin), kRoundTripRad);
}

TEST(FisheyeCamera, ThetaMapMarksPixelsOutsideTheModel) {
  FisheyeIntrinsics in = ideal();
  in.width = 64;
  in.height = 64;
  in.cx = 31.5;
  in.cy = 31.5;
  in.f_px = 10;
  in.distortion = {-0.2};  // folds at 1.29 rad, r = 10·(1.29 - 0.2·1.29³) = 8.6 px
  const cv::Mat theta = FisheyeCamera(in).theta_map();
  // Pixel (32, 31) is (0.5, -0.5) px from the centre: θ_d = r / f = 0.70711 / 10.
  EXPECT_NEAR(theta.at<float>(31, 32), *FisheyeCamera(in).undistort(std::hypot(0.5, 0.5) / 10), 1e-6);
  EXPECT_TRUE(std::isinf(theta.at<float>(0, 0)));
}

}  // namespace
}  // namespace omnilux
