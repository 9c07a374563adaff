#include "pipeline/calibration/tsai_camera.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include <Eigen/Dense>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"

namespace omnilux {
namespace {

// The expected pixels below were computed by hand from Tsai's equations, the cubic's
// root found with mpmath (30 digits); double rounding in the model is ~1e-13 px.
constexpr double kHandDerivedTolerancePx = 1e-9;
// project ∘ ray_through_pixel must be exact to this relative error (the renderer's need).
constexpr double kRoundTripRelative = 1e-9;
constexpr double kEps = std::numeric_limits<double>::epsilon();

// Pincushion: R = I, T = (0, 0, 10), f = 2, κ1 = 0.5, dpx = dpy = 0.01, sx = 1, C = (320, 240).
// World (1, 0.5, 0) -> Xu = 0.2, Yu = 0.1, s = κ1 Ru² = 0.025, g = root of s g³ + g = 1.
TsaiCamera pincushion_camera() {
  TsaiCamera camera;
  camera.intrinsics.f = 2.0;
  camera.intrinsics.kappa1 = 0.5;
  camera.intrinsics.dpx = camera.intrinsics.dpy = 0.01;
  camera.intrinsics.cx = 320;
  camera.intrinsics.cy = 240;
  camera.T = {0, 0, 10};
  return camera;
}

// Barrel, with a rotation, sx != 1 and non-square pixels: R = Rz(90°), T = (0.1, -0.2, 5),
// f = 1, κ1 = -2, sx = 1.1, dpx = 0.02, dpy = 0.01, C = (100, 80).
TsaiCamera barrel_camera() {
  TsaiCamera camera;
  camera.intrinsics.f = 1.0;
  camera.intrinsics.kappa1 = -2.0;
  camera.intrinsics.sx = 1.1;
  camera.intrinsics.dpx = 0.02;
  camera.intrinsics.dpy = 0.01;
  camera.intrinsics.cx = 100;
  camera.intrinsics.cy = 80;
  camera.R << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  camera.T = {0.1, -0.2, 5};
  return camera;
}

TEST(TsaiCamera, ProjectsAPointWherePincushionFormulaSays) {
  const Eigen::Vector2d pixel = pincushion_camera().project({1.0, 0.5, 0.0});
  EXPECT_NEAR(pixel.x(), 339.534132509142605, kHandDerivedTolerancePx);
  EXPECT_NEAR(pixel.y(), 249.767066254571303, kHandDerivedTolerancePx);
}

TEST(TsaiCamera, ProjectsAPointWhereBarrelFormulaSays) {
  // R w + T = (-0.4, 0.3, 1) + T = (-0.3, 0.1, 6): Xu = -0.05, Yu = 1/60, s = -1/180.
  const Eigen::Vector2d pixel = barrel_camera().project({0.3, 0.4, 1.0});
  EXPECT_NEAR(pixel.x(), 97.2344617859836445, kHandDerivedTolerancePx);
  EXPECT_NEAR(pixel.y(), 81.6760837660705186, kHandDerivedTolerancePx);
}

TEST(TsaiCamera, ImageCentreIsTheImageOfTheOpticalAxis) {
  const TsaiCamera camera = barrel_camera();
  const Eigen::Vector3d on_axis = camera.R.transpose() * (Eigen::Vector3d(0, 0, 3) - camera.T);
  const Eigen::Vector2d pixel = camera.project(on_axis);
  EXPECT_NEAR(pixel.x(), 100.0, kHandDerivedTolerancePx);
  EXPECT_NEAR(pixel.y(), 80.0, kHandDerivedTolerancePx);
}

TEST(TsaiCamera, PointOnOrBehindTheCameraHasNoImage) {
  const TsaiCamera camera = pincushion_camera();  // camera plane z_c = 0 is world z = -10
  EXPECT_TRUE(camera.project({0.0, 0.0, -10.0}).array().isNaN().all());
  EXPECT_TRUE(camera.project({1.0, 2.0, -11.0}).array().isNaN().all());
  EXPECT_FALSE(camera.project({1.0, 2.0, -9.0}).array().isNaN().any());
}

TEST(TsaiCamera, PointBeyondMaximumBarrelRadiusLandsOnIt) {
  TsaiCamera camera = barrel_camera();  // κ1 = -2: Rd max = sqrt(1/6), Ru max = (2/3) Rd max
  camera.R.setIdentity();
  camera.T = {0, 0, 1};
  const Eigen::Vector2d pixel = camera.project({0.7, 0.0, 0.0});  // Ru = 0.7 > 0.272
  const Eigen::Vector2d sensor = camera.sensor_from_pixel(pixel);
  EXPECT_NEAR(sensor.x(), 0.408248290463863016, 1e-12);
  EXPECT_NEAR(sensor.y(), 0.0, 1e-12);
}

TEST(TsaiCamera, RayThroughPixelIsClosedFormUndistortion) {
  // Pixel (370, 240) of the pincushion camera: Xd = 0.5, Yd = 0, Xu = 0.5 (1 + 0.5 · 0.25)
  // = 0.5625; direction ∝ (0.5625, 0, 2); the camera centre is (0, 0, -10).
  const Ray ray = pincushion_camera().ray_through_pixel({370.0, 240.0});
  const double norm = std::hypot(0.5625, 2.0);
  EXPECT_NEAR(ray.origin.x(), 0.0, kHandDerivedTolerancePx);
  EXPECT_NEAR(ray.origin.z(), -10.0, kHandDerivedTolerancePx);
  EXPECT_NEAR(ray.direction.x(), 0.5625 / norm, 1e-15);
  EXPECT_NEAR(ray.direction.y(), 0.0, 1e-15);
  EXPECT_NEAR(ray.direction.z(), 2.0 / norm, 1e-15);
}

// For cameras of every kind of distortion, a ray through any pixel images back to it,
// and the ray through the image of a point passes through the point.
TEST(TsaiCamera, ProjectAndRayRoundTripExactly) {
  const double kappas[] = {0.0, 1e-14, -1e-14, 1e-9, 2e-7, -2e-7, 1e-6, -1e-6};  // pixel units⁻²
  std::mt19937 rng(20240611);
  for (const double kappa1 : kappas) {
    TsaiCamera camera = look_at_camera({0.3, -0.6, 0.5}, {0.0, 0.0, 0.0}, {0, 0, 1}, 800.0, 1280, 960, kappa1);
    camera.intrinsics.sx = 1.02;
    camera.intrinsics.cx += 7.5;
    // κ1 = -1e-6 px⁻² puts the barrel limit at 577 px from the centre: stay inside it.
    const double rd_max = kappa1 < 0 ? std::sqrt(-1.0 / (3.0 * kappa1)) : 1e9;
    std::uniform_real_distribution<double> u(0.0, 1279.0), v(0.0, 959.0), t(0.1, 5.0);
    int checked = 0;
    while (checked < 500) {
      const Eigen::Vector2d pixel(u(rng), v(rng));
      if (camera.sensor_from_pixel(pixel).norm() > 0.95 * rd_max) continue;
      const Ray ray = camera.ray_through_pixel(pixel);
      ASSERT_NEAR(ray.direction.norm(), 1.0, 4 * kEps);
      const Eigen::Vector2d back = camera.project(ray.at(t(rng)));
      ASSERT_LE((back - pixel).norm(), kRoundTripRelative * pixel.norm()) << "kappa1 " << kappa1 << " pixel " << pixel.transpose();
      ++checked;
    }
    std::uniform_real_distribution<double> w(-0.1, 0.1);
    for (int i = 0; i < 200; ++i) {
      const Eigen::Vector3d point(w(rng), w(rng), w(rng));
      const Eigen::Vector2d pixel = camera.project(point);
      const Ray ray = camera.ray_through_pixel(pixel);
      const Eigen::Vector3d offset = point - ray.origin;
      const double miss = (offset - offset.dot(ray.direction) * ray.direction).norm();
      ASSERT_LE(miss, kRoundTripRelative * offset.norm()) << "kappa1 " << kappa1;
    }
  }
}

double cubic_residual(double s, double g) { return s * g * g * g + g - 1.0; }

TEST(DistortedRadiusRatio, NoDistortionIsExactlyOne) {
  bool clamped = true;
  EXPECT_EQ(distorted_radius_ratio(0.0, &clamped), 1.0);
  EXPECT_FALSE(clamped);
  EXPECT_EQ(distort_sensor({0.0, 0.0}, -3.0), Eigen::Vector2d(0.0, 0.0));
  EXPECT_EQ(distort_sensor({0.3, -0.2}, 0.0), Eigen::Vector2d(0.3, -0.2));
}

TEST(DistortedRadiusRatio, RootToRoundingOverEveryBranch) {
  // Tiny |s| (series start), both sides of the series threshold, Cardan's one-root
  // (s > 0) and three-root (s < 0) branches, up to near the barrel limit.
  const double samples[] = {1e-300, -1e-300, 1e-16, -1e-16, 1e-8,  -1e-8,  0.0499, -0.0499, 0.0501,
                            -0.0501, 0.01,  -0.01, 0.1,   -0.1,  1.0,    10.0,    1e6,      -0.148};
  for (const double s : samples) {
    bool clamped = true;
    const double g = distorted_radius_ratio(s, &clamped);
    EXPECT_FALSE(clamped) << s;
    EXPECT_GT(g, 0.0) << s;
    // |h(g)| at the correctly rounded root is a few ulps of the terms s g³ and g.
    EXPECT_LE(std::abs(cubic_residual(s, g)), 4 * kEps * (std::abs(s * g * g * g) + g + 1.0)) << s;
  }
}

TEST(DistortedRadiusRatio, PhysicalRootIsTheSmallerPositiveOne) {
  // s = -0.1: roots of -0.1 g³ + g - 1 = 0 are ≈ 1.1535, 2.4236 and -3.5771.
  EXPECT_NEAR(distorted_radius_ratio(-0.1), 1.15346, 1e-5);
}

TEST(DistortedRadiusRatio, ContinuousAcrossTheSeriesThreshold) {
  const double below = distorted_radius_ratio(std::nextafter(0.05, 0.0));
  const double above = distorted_radius_ratio(0.05);
  EXPECT_NEAR(below, above, 4 * kEps);
  const double below_neg = distorted_radius_ratio(std::nextafter(-0.05, 0.0));
  const double above_neg = distorted_radius_ratio(-0.05);
  EXPECT_NEAR(below_neg, above_neg, 4 * kEps);
}

TEST(DistortedRadiusRatio, BarrelLimitIsTheDoubleRootAndBeyondItClamps) {
  bool clamped = true;
  // At s = -4/27 the physical root meets the second one at g = 3/2.
  EXPECT_NEAR(distorted_radius_ratio(-4.0 / 27.0, &clamped), 1.5, 1e-7);
  EXPECT_FALSE(clamped);
  // Beyond it: Rd = sqrt(-1 / (3 κ1)), i.e. g = 1 / sqrt(-3 s).
  EXPECT_DOUBLE_EQ(distorted_radius_ratio(-0.5, &clamped), 1.0 / std::sqrt(1.5));
  EXPECT_TRUE(clamped);
  EXPECT_DOUBLE_EQ(distorted_radius_ratio(-1e9, &clamped), 1.0 / std::sqrt(3e9));
  EXPECT_TRUE(clamped);
}

TEST(DistortSensor, InvertsUndistortSensor) {
  const Eigen::Vector2d d(0.12, -0.07);
  for (const double kappa1 : {-3.0, -0.5, 0.5, 3.0}) {
    const Eigen::Vector2d u = undistort_sensor(d, kappa1);
    EXPECT_LE((distort_sensor(u, kappa1) - d).norm(), 4 * kEps) << kappa1;
  }
}

TEST(LookAtCamera, LooksAtTheTargetWithUpUp) {
  const Eigen::Vector3d position(0.1, -1.0, 0.8), target(0.05, 0.02, 0.0);
  const TsaiCamera camera = look_at_camera(position, target, {0, 0, 1}, 900.0, 640, 480);
  EXPECT_NEAR((camera.R * camera.R.transpose() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-15);
  EXPECT_NEAR(camera.R.determinant(), 1.0, 1e-15);
  EXPECT_LE((camera.centre() - position).norm(), 1e-15);
  const Eigen::Vector2d centre = camera.project(target);
  EXPECT_NEAR(centre.x(), 319.5, 1e-9);  // the middle of 640 pixels centred on integers
  EXPECT_NEAR(centre.y(), 239.5, 1e-9);
  EXPECT_LT(camera.project(target + Eigen::Vector3d(0, 0, 0.01)).y(), centre.y());  // up is up
  EXPECT_GT(camera.project(target + Eigen::Vector3d(0.01, 0, 0)).x(), centre.x());  // +x is right
  EXPECT_DOUBLE_EQ(camera.focal_px_x(), 900.0);
  EXPECT_DOUBLE_EQ(camera.focal_px_y(), 900.0);
}

TEST(LookAtCamera, RejectsDegeneratePoses) {
  EXPECT_THROW(look_at_camera({0, 0, 1}, {0, 0, 0}, {0, 0, 1}, 900, 640, 480), Error);
  EXPECT_THROW(look_at_camera({0, 0, 1}, {0, 0, 1}, {0, 1, 0}, 900, 640, 480), Error);
  EXPECT_THROW(look_at_camera({0, 0, 1}, {0, 0, 0}, {0, 1, 0}, 0.0, 640, 480), Error);
  EXPECT_THROW(look_at_camera({0, 0, 1}, {0, 0, 0}, {0, 1, 0}, 900, 0, 480), Error);
}

TEST(RollPitchYaw, MatchesWillsonsMatrixAndRoundTrips) {
  const double rx = 0.34939630141, ry = 0.087723787439, rz = 1.5359584785;  // cc_cpcc.dat
  const double sa = std::sin(rx), ca = std::cos(rx), sb = std::sin(ry), cb = std::cos(ry);
  const double sg = std::sin(rz), cg = std::cos(rz);
  Eigen::Matrix3d willson;  // apply_RPY_transform, written out
  willson << cb * cg, cg * sa * sb - ca * sg, sa * sg + ca * cg * sb, cb * sg, sa * sb * sg + ca * cg,
      ca * sb * sg - cg * sa, -sb, cb * sa, ca * cb;
  EXPECT_LE((rotation_from_rpy({rx, ry, rz}) - willson).norm(), 1e-15);
  EXPECT_LE((rpy_from_rotation(willson) - Eigen::Vector3d(rx, ry, rz)).norm(), 1e-14);
}

class TsaiCameraFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("omnilux_tsai_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string write(const std::string& name, const std::string& text) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path) << text;
    return path;
  }
  std::string write(const std::string& name, const nlohmann::json& json) { return write(name, json.dump()); }

  std::filesystem::path dir_;
};

TEST_F(TsaiCameraFile, RoundTripsExactly) {
  TsaiCamera camera = barrel_camera();
  camera.R = rotation_from_rpy({0.3, -0.2, 1.1});
  camera.intrinsics = TsaiIntrinsics::from_sensor(576, 576, 0.023, 0.023, 576, 384);
  camera.intrinsics.f = 257.13342658;
  camera.intrinsics.kappa1 = -5.9541198822e-4;
  const std::string path = (dir_ / "camera.json").string();
  ASSERT_TRUE(save_tsai_camera(path, camera, nlohmann::json{{"rms_px", 0.25}, {"verdict", "ok"}}).ok());
  const Result<TsaiCamera> loaded = load_tsai_camera(path);
  ASSERT_TRUE(loaded.ok()) << loaded.error().message;
  EXPECT_EQ(*loaded, camera);
  std::ifstream in(path);
  const nlohmann::json json = nlohmann::json::parse(in);
  for (const char* key : {"f", "kappa1", "cx", "cy", "sx", "R", "T", "rms_px", "verdict"}) {
    EXPECT_TRUE(json.contains(key)) << key;
  }
}

TEST_F(TsaiCameraFile, RejectsMalformedFilesNamingFileAndField) {
  const nlohmann::json good = tsai_camera_to_json(pincushion_camera());
  struct Case {
    std::string what;
    nlohmann::json json;
    std::string field;
  };
  std::vector<Case> cases;
  auto with = [&](const std::string& what, auto change, const std::string& field) {
    nlohmann::json j = good;
    change(j);
    cases.push_back({what, j, field});
  };
  with("missing f", [](nlohmann::json& j) { j.erase("f"); }, "f: missing");
  with("f is text", [](nlohmann::json& j) { j["f"] = "257"; }, "f: must be a finite number");
  with("negative f", [](nlohmann::json& j) { j["f"] = -1.0; }, "f: must be a positive number");
  with("R has 2 rows", [](nlohmann::json& j) { j["R"].erase(2); }, "R: must be 3 rows of 3 numbers");
  with("R row short", [](nlohmann::json& j) { j["R"][1] = {0.0, 1.0}; }, "R[1]: must be an array of 3 numbers");
  with("R sheared", [](nlohmann::json& j) { j["R"][0][1] = 0.1; }, "R: is not orthonormal");
  with("R mirrored", [](nlohmann::json& j) { j["R"][2][2] = -1.0; }, "R: is a reflection");
  with("T missing", [](nlohmann::json& j) { j.erase("T"); }, "T: missing");
  with("T element", [](nlohmann::json& j) { j["T"][2] = nullptr; }, "T[2]: must be a finite number");
  with("sensor dpx", [](nlohmann::json& j) { j["sensor"]["dpx"] = 0.0; }, "sensor.dpx: must be a positive number");
  with("sx zero", [](nlohmann::json& j) { j["sx"] = 0.0; }, "sx: must be a positive number");
  with("image size", [](nlohmann::json& j) { j["image_size"] = {640.5, 480}; }, "image_size: must be two");
  // With an image size, a camera must be one that images it.
  with("f beyond any lens", [](nlohmann::json& j) { j["image_size"] = {640, 480}, j["f"] = 1e300; },
       "f: 1e+302 px is more than 200 times");  // f / dpy, dpy = 0.01
  with("kappa1 folds the image", [](nlohmann::json& j) { j["image_size"] = {640, 480}, j["kappa1"] = 1e30; },
       "kappa1: 1e+30 distorts the image's corner");
  for (const Case& c : cases) {
    const std::string path = write("bad.json", c.json);
    const Result<TsaiCamera> loaded = load_tsai_camera(path);
    ASSERT_FALSE(loaded.ok()) << c.what;
    EXPECT_EQ(loaded.error().code, ErrorCode::kInvalidInput) << c.what;
    EXPECT_THAT(loaded.error().message, ::testing::StartsWith(path + ": " + c.field)) << c.what;
    EXPECT_EQ(loaded.error().message.find('\n'), std::string::npos) << c.what;
  }
}

TEST_F(TsaiCameraFile, RejectsNonJsonAndMissingFiles) {
  const std::string path = write("broken.json", std::string("{\"f\": 1,"));
  const Result<TsaiCamera> broken = load_tsai_camera(path);
  ASSERT_FALSE(broken.ok());
  EXPECT_THAT(broken.error().message, ::testing::StartsWith(path + ": not valid JSON"));
  const Result<TsaiCamera> missing = load_tsai_camera((dir_ / "absent.json").string());
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
}

}  // namespace
}  // namespace omnilux
