#include "render/table_patch.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "core/error.h"
#include "render/light_integrator.h"
#include "render/map_radiance_field.h"

namespace omnilux {
namespace {

// A camera 0.5 m above the table looking straight down: every pixel sees the table.
TsaiCamera overhead() { return look_at_camera({0, 0, 0.5}, {0, 0, 0}, {0, 1, 0}, 300, 160, 120); }

// A frame of code `code` in every channel but a brighter left half.
cv::Mat frame_with_halves(std::uint8_t left, std::uint8_t right) {
  cv::Mat frame(120, 160, CV_8UC3, cv::Scalar::all(right));
  frame.colRange(0, 80).setTo(cv::Scalar::all(left));
  return frame;
}

// Bilinear sampling of a float image reproduces a constant exactly but for float
// rounding.
constexpr float kFloatRounding = 1e-6f;

TEST(TablePatch, TheFrameOverTheScaleIsTheTablesRadiance) {
  const ResponseLut response = ResponseLut::srgb();
  const std::array<float, 3> scale = {0.5f, 0.25f, 0.125f};
  const TsaiCamera camera = overhead();
  const TablePatch table = table_patch_from_frame(frame_with_halves(200, 100), response, scale, camera, {0, 0, 0, 0});
  EXPECT_EQ(table.max_m.x(), kUnboundedTableHalfM);
  // A point the right half of the image sees.
  const Ray right_ray = camera.ray_through_pixel({120, 60});
  const Eigen::Vector3d right = right_ray.at(-right_ray.origin.z() / right_ray.direction.z());
  const Eigen::Vector3f l = table.radiance_at(right);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(l[c] / (response.to_linear(100) / scale[c]), 1.0f, kFloatRounding);
  // Outside the image: the median of the table's pixels (half at 200, half at 100: the
  // upper middle, 200).
  const Eigen::Vector3f outside = table.radiance_at({3, 3, 0});
  EXPECT_NEAR(outside[0] / (response.to_linear(200) / scale[0]), 1.0f, kFloatRounding);
}

TEST(TablePatch, PixelsOffTheTableSaturatedOrBlackAreNotTheTables) {
  const ResponseLut response = ResponseLut::srgb();
  const TsaiCamera camera = overhead();
  cv::Mat frame = frame_with_halves(255, 100);
  frame.rowRange(0, 10).setTo(cv::Scalar::all(0));
  // A table 0.1 m wide about the origin: the camera sees beyond it.
  const TablePatch table = table_patch_from_frame(frame, response, {1, 1, 1}, camera, {-0.05, -0.05, 0.05, 0.05});
  EXPECT_EQ(table.image_mask.at<std::uint8_t>(60, 20), 0) << "saturated";
  EXPECT_EQ(table.image_mask.at<std::uint8_t>(5, 120), 0) << "black";
  EXPECT_NE(table.image_mask.at<std::uint8_t>(60, 100), 0) << "on the table";
  const Ray far_ray = camera.ray_through_pixel({159, 119});
  const Eigen::Vector3d far = far_ray.at(-far_ray.origin.z() / far_ray.direction.z());
  ASSERT_GT(far.x(), 0.05);
  EXPECT_EQ(table.image_mask.at<std::uint8_t>(119, 159), 0) << "beyond the table";
  EXPECT_NEAR(table.radiance.x() / response.to_linear(100), 1.0f, kFloatRounding);
}

TEST(TablePatch, BadInputIsRefused) {
  const TsaiCamera camera = overhead();
  EXPECT_THROW(table_patch_from_frame(cv::Mat(10, 10, CV_8UC1), ResponseLut::srgb(), {1, 1, 1}, camera, {}), Error);
  EXPECT_THROW(table_patch_from_frame(frame_with_halves(1, 2), ResponseLut::srgb(), {1, 0, 1}, camera, {}), Error);
}

// The ν = 14 dome's cosine-weighted sum over a hemisphere is within 0.3% of π (the
// GeodesicDome tests); the table's 10 m half size misses (0.05 / 10)² of it.
constexpr double kDomeQuadrature = 0.005;

TEST(TablePatch, AnUndersideSeesTheTableAsPiL) {
  // An empty map: above the table only the dark, below it the table.
  RadianceMap map;
  map.vertices = {{-5, -5, 3}, {5, -5, 3}, {0, 5, 3}};
  map.triangles = {{0, 1, 2}};
  map.vertex_radiance_rgb.assign(3, Eigen::Vector3f::Zero());
  map.triangle_confidence = {1.f};
  map.triangle_source = {TriangleSource::kStereo};
  const ResponseLut response = ResponseLut::linear();
  const TablePatch table =
      table_patch_from_frame(cv::Mat(120, 160, CV_8UC3, cv::Scalar::all(128)), response, {1, 1, 1}, overhead(), {});
  const ObjectScene none({});
  const MapRadianceField without(map);
  const MapRadianceField with(map, table);
  const Eigen::Vector3d point(0.01, 0.02, 0.05), down(0, 0, -1);
  EXPECT_EQ(LightIntegrator(without, none, 14, {}).irradiance(point, down, false).maxCoeff(), 0.0);
  const Eigen::Vector3d e = LightIntegrator(with, none, 14, {}).irradiance(point, down, false);
  EXPECT_NEAR(e.x() / (std::numbers::pi * response.to_linear(128)), 1.0, kDomeQuadrature);
}

}  // namespace
}  // namespace omnilux
