#include "render/relight.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "core/error.h"
#include "pipeline/map/map_builder.h"
#include "render/layer_renderer.h"
#include "render/light_transfer.h"
#include "render/map_radiance_field.h"
#include "sim/synthetic/map_synthetic.h"

namespace omnilux {
namespace {

VirtualObject sphere(const char* name, const Eigen::Vector3d& centre, double radius, const Material& material) {
  return {name, transformed(make_sphere(), radius, Eigen::Matrix3d::Identity(), centre), material};
}

std::vector<VirtualObject> test_objects() {
  return {sphere("matte", {-0.05, 0, 0.05}, 0.05, matte_material()),
          sphere("shiny", {0.08, 0.02, 0.04}, 0.04, shiny_metal_material())};
}

const LensFalloff& falloff() {
  static const LensFalloff f = LensFalloff::sato1999();
  return f;
}

FisheyeCamera fisheye(const std::array<double, 3>& position) {
  return FisheyeCamera(FisheyeIntrinsics::equidistant(384, 384, 185), CameraPose::from_config(position, {0, 0, 0}));
}

// The synthetic room's map from C1 = (0.25, 0.05, 0), C2 = (-0.25, -0.05, 0).
RadianceMap room_map(const SyntheticRoom& room, const std::array<double, 3>& c1 = {0.25, 0.05, 0}) {
  const FisheyeCamera cam1 = fisheye(c1), cam2 = fisheye({-0.25, -0.05, 0});
  MapOptions options;
  options.feature_count = 500;
  return build_radiance_map({room.render(cam1, falloff(), 0.0, 1), cam1}, {room.render(cam2, falloff(), 0.0, 2), cam2},
                            options, falloff());
}

const TsaiCamera& viewport() {
  static const TsaiCamera camera = look_at_camera({0, -0.45, 0.3}, {0, 0, 0.03}, {0, 0, 1}, 220, 160, 120);
  return camera;
}

RenderOptions render_options() {
  RenderOptions options;
  options.dome_frequency = 8;
  return options;
}

struct LayerDifference {
  double object = 0;  // largest |a - b| over the object pixels, over the largest radiance
  double ratio = 0;   // largest |a - b| of the shadow ratio
  double ratio_mae = 0;   // mean |a - b| of the shadow ratio where either is in shadow
};

// Where either ratio is below this, the pixel is in shadow (as the composite metrics say).
constexpr float kInShadow = 0.98f;

LayerDifference difference(const Layers& a, const Layers& b) {
  LayerDifference d;
  double peak = 0, worst = 0, ratio_sum = 0;
  std::size_t shadow_values = 0;
  for (int y = 0; y < a.size().height; ++y) {
    for (int x = 0; x < a.size().width; ++x) {
      if (a.coverage.at<float>(y, x) > 0) {
        const cv::Vec3f u = a.object_radiance.at<cv::Vec3f>(y, x), v = b.object_radiance.at<cv::Vec3f>(y, x);
        for (int c = 0; c < 3; ++c) {
          peak = std::max(peak, static_cast<double>(std::abs(v[c])));
          worst = std::max(worst, static_cast<double>(std::abs(u[c] - v[c])));
        }
      }
      const cv::Vec3f r = a.shadow_ratio.at<cv::Vec3f>(y, x), s = b.shadow_ratio.at<cv::Vec3f>(y, x);
      for (int c = 0; c < 3; ++c) {
        d.ratio = std::max(d.ratio, static_cast<double>(std::abs(r[c] - s[c])));
        if (r[c] < kInShadow || s[c] < kInShadow) ratio_sum += std::abs(r[c] - s[c]), ++shadow_values;
      }
    }
  }
  d.object = peak > 0 ? worst / peak : 0;
  d.ratio_mae = shadow_values > 0 ? ratio_sum / shadow_values : 0;
  return d;
}

// The split sums are the sums, in floats: relit with the same map, the layers are the
// render's to float rounding; the shadow ratio also to the blocked parts too small to
// keep (kMinTransferRatio of E1), which relight to no shadow.
constexpr double kSameMapTolerance = 1e-4;
constexpr double kSameMapRatioTolerance = kMinTransferRatio + kSameMapTolerance;

TEST(Relight, TheSameMapGivesTheRenderedLayersBack) {
  const SyntheticRoom room;
  const RadianceMap map = room_map(room);
  const ViewportRender rendered = render_viewport(map, viewport(), test_objects(), render_options());
  ASSERT_TRUE(rendered.transfer);
  EXPECT_GT(transfer_components(*rendered.transfer), GeodesicDome::node_count(kRelightDimFrequency));
  EXPECT_GT(transfer_memory_bytes(*rendered.transfer), 0u);
  Result<RelightResult> relit = relight(*rendered.transfer, map, std::nullopt);
  ASSERT_TRUE(relit.ok()) << relit.error().message;
  const LayerDifference d = difference(rendered.layers, relit->layers);
  EXPECT_LT(d.object, kSameMapTolerance);
  EXPECT_LT(d.ratio, kSameMapRatioTolerance);
  EXPECT_LT(relit->estimated_rel_error, kSameMapTolerance);
  for (const Eigen::Vector3d& s : relit->scales) EXPECT_NEAR(s.maxCoeff(), 1.0, kSameMapTolerance);
  EXPECT_EQ(cv::countNonZero(rendered.layers.coverage != relit->layers.coverage), 0);
}

// Keeping the transfer does not change what is rendered (beyond the shadow rays a
// cluster of two components takes, none here: one lamp).
TEST(Relight, KeepingTheTransferRendersTheSameLayers) {
  const SyntheticRoom room;
  const RadianceMap map = room_map(room);
  RenderOptions plain = render_options();
  plain.relight = false;
  const ViewportRender with = render_viewport(map, viewport(), test_objects(), render_options());
  const ViewportRender without = render_viewport(map, viewport(), test_objects(), plain);
  EXPECT_FALSE(without.transfer);
  const LayerDifference d = difference(without.layers, with.layers);
  EXPECT_LT(d.object, kSameMapTolerance);
  EXPECT_LT(d.ratio, kSameMapTolerance);
}

// The lamp at half its radiance: the relit layers against a full render of the new map.
// The lamp's own light halves exactly and the walls it lights dim with it; what is left
// is the dim bins' spread and the new map's own differences (its mesh and bright
// threshold move with the light). Measured: 0.14 % of the peak object radiance at the
// worst pixel, 1.6e-4 mean ratio error (one penumbra pixel 0.021 off, where the new
// mesh moved a lamp patch).
constexpr double kDimmedLampObjectTolerance = 0.005;
constexpr double kDimmedLampRatioMaeTolerance = 1e-3;
constexpr double kDimmedLampRatioTolerance = 0.05;
// The estimated error: the walls' light does not halve alike everywhere (the lamp's
// falloff over them); measured 0.05 %.
constexpr double kDimmedLampEstimateTolerance = 0.01;

TEST(Relight, ALampAtHalfItsRadianceRelightsCloseToAFullRender) {
  const SyntheticRoom room;
  const RadianceMap before = room_map(room);
  SyntheticRoom dimmed = room;
  dimmed.lamp_radiance = room.lamp_radiance / 2;
  const RadianceMap after = room_map(dimmed);
  const ViewportRender rendered = render_viewport(before, viewport(), test_objects(), render_options());
  Result<RelightResult> relit = relight(*rendered.transfer, after, std::nullopt);
  ASSERT_TRUE(relit.ok()) << relit.error().message;
  const ViewportRender full = render_viewport(after, viewport(), test_objects(), render_options());
  const LayerDifference d = difference(relit->layers, full.layers);
  EXPECT_LT(d.object, kDimmedLampObjectTolerance);
  EXPECT_LT(d.ratio_mae, kDimmedLampRatioMaeTolerance);
  EXPECT_LT(d.ratio, kDimmedLampRatioTolerance);
  ASSERT_GE(relit->scales.size(), 1u);
  // The lamp is the first (only) bright region.
  EXPECT_NEAR(relit->scales[0].y(), 0.5, 0.01);
  EXPECT_LT(relit->estimated_rel_error, kDimmedLampEstimateTolerance);
}

TEST(Relight, AMovedLampIsANewLightAndRefused) {
  const SyntheticRoom room;
  SyntheticRoom moved = room;
  moved.lamp_m += Eigen::Vector4d(0.9, 0.9, 0.5, 0.5);
  const ViewportRender rendered = render_viewport(room_map(room), viewport(), test_objects(), render_options());
  Result<RelightResult> relit = relight(*rendered.transfer, room_map(moved), std::nullopt);
  ASSERT_FALSE(relit.ok());
  EXPECT_EQ(relit.error().code, ErrorCode::kUnsupported);
  EXPECT_NE(relit.error().message.find("a new light"), std::string::npos) << relit.error().message;
}

TEST(Relight, MovedWallsAreRefused) {
  const SyntheticRoom room;
  SyntheticRoom wider = room;
  wider.min_m.x() *= 1.6;
  wider.max_m.x() *= 1.6;
  wider.max_m.y() *= 1.6;
  const ViewportRender rendered = render_viewport(room_map(room), viewport(), test_objects(), render_options());
  Result<RelightResult> relit = relight(*rendered.transfer, room_map(wider), std::nullopt);
  ASSERT_FALSE(relit.ok());
  EXPECT_EQ(relit.error().code, ErrorCode::kUnsupported);
  EXPECT_NE(relit.error().message.find("surfaces moved"), std::string::npos) << relit.error().message;
}

TEST(Relight, AMovedFisheyeIsRefused) {
  const SyntheticRoom room;
  const ViewportRender rendered = render_viewport(room_map(room), viewport(), test_objects(), render_options());
  Result<RelightResult> relit = relight(*rendered.transfer, room_map(room, {0.3, 0.05, 0}), std::nullopt);
  ASSERT_FALSE(relit.ok());
  EXPECT_EQ(relit.error().code, ErrorCode::kUnsupported);
  EXPECT_NE(relit.error().message.find("FEV1 moved"), std::string::npos) << relit.error().message;
}

TEST(Relight, ATableTopTheTransferDidNotHaveIsRefused) {
  const SyntheticRoom room;
  const RadianceMap map = room_map(room);
  const ViewportRender rendered = render_viewport(map, viewport(), test_objects(), render_options());
  TablePatch table;
  Result<RelightResult> relit = relight(*rendered.transfer, map, table);
  ASSERT_FALSE(relit.ok());
  EXPECT_EQ(relit.error().code, ErrorCode::kUnsupported);
}

TEST(Relight, AStopRequestCancels) {
  const SyntheticRoom room;
  const RadianceMap map = room_map(room);
  const ViewportRender rendered = render_viewport(map, viewport(), test_objects(), render_options());
  std::stop_source stop;
  stop.request_stop();
  Result<RelightResult> relit = relight(*rendered.transfer, map, std::nullopt, stop.get_token());
  ASSERT_FALSE(relit.ok());
  EXPECT_EQ(relit.error().code, ErrorCode::kCancelled);
}

}  // namespace
}  // namespace omnilux
