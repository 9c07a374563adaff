// The radiance map of every scene in config/scenes/ (the lab and its hard cases: a lamp
// at the horizon or along the baseline, a saturated window, a dark room, a featureless
// ceiling, a strong vignetting, an open courtyard) from its fisheye's ideal captures:
// each degrades gracefully, to a coarser map with a warning, never to an error or a
// number that is not one; the lens that falls off otherwise than the map's model is
// told from the others.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>

#include "pipeline/map/features.h"
#include "pipeline/map/lens_falloff.h"
#include "pipeline/map/map_builder.h"
#include "sim/scene_loader.h"
#include "sim/sim_rig.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

const fs::path kScenes = fs::path(OMNILUX_SOURCE_DIR) / "config" / "scenes";
// A quarter of the pixels per axis (256² fisheye images): enough structure for a map,
// a few seconds per scene.
constexpr double kScale = 0.25;
// The lab has texture everywhere: even at a quarter size it triangulates more points
// than the builder's few-points warning level (30).
constexpr int kLabMinPoints = 30;

// A true lamp corner's distance to the map's nearest vertex, over its distance from C1
// (the matrix's lamp_corner_rel for one corner).
double corner_rel(const RadianceMap& map, const Eigen::Vector3d& corner, const Eigen::Vector3d& c1) {
  double best = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& v : map.vertices) best = std::min(best, (v - corner).norm());
  return best / (corner - c1).norm();
}

RadianceMap map_of(const fs::path& file, RadianceMapBuilder& builder) {
  SceneOptions scene = scaled_scene(load_scene(file).value(), kScale);
  // Direct light on a coarse lightmap: the map needs contrast, not a converged bake.
  scene.lighting = {.bounces = 1, .emitter_samples = 2, .hemisphere_samples = 3, .table_hemisphere_samples = 3,
                    .cell_m = 0.5, .table_cell_m = 0.2, .texel_m = 0.02};
  const SimRig rig(scene);
  auto capture = [&](const std::string& tag) {
    cv::Mat factor;
    cv::merge(std::vector<cv::Mat>(3, rig.fisheye_factor(tag)), factor);
    return FisheyeCapture{rig.fisheye_radiance(tag).mul(factor), rig.fisheye_camera(tag)};
  };
  return builder.build(capture("C1"), capture("C2"), MapOptions{});
}

TEST(MapHardCases, EverySceneGivesAFiniteConsistentMap) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(kScenes)) {
    if (e.path().extension() == ".toml") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 9u);
  RadianceMapBuilder builder(LensFalloff::sato1999());
  for (const fs::path& f : files) {
    SCOPED_TRACE(f.stem().string());
    RadianceMap map;
    ASSERT_NO_THROW(map = map_of(f, builder));
    EXPECT_NO_THROW(map.check_consistent());
    for (const auto& v : map.vertices) ASSERT_TRUE(v.allFinite());
    for (const auto& r : map.vertex_radiance_rgb) ASSERT_TRUE(r.allFinite() && r.minCoeff() >= 0);
    for (float c : map.triangle_confidence) ASSERT_TRUE(c >= 0 && c <= 1);
    EXPECT_GT(map.stats.triangles_ground, 0);
    // Overhead is always covered: by the mesh's texture or the distant environment.
    EXPECT_TRUE(map.environment_radiance({0, 0, 1}));
    // A map without a stereo point says so.
    if (map.stats.points == 0) {
      EXPECT_FALSE(map.stats.warnings.empty());
    }
    if (f.stem() == "lab") {
      EXPECT_GT(map.stats.points, kLabMinPoints);
    }
    // The falloff check tells the vignetted lens from the others, which the map's
    // falloff model fits.
    const bool falloff_warned =
        map.stats.warned(map_warning::kFalloffMismatch) || map.stats.warned(map_warning::kFalloffFitted);
    EXPECT_EQ(falloff_warned, f.stem() == "vignetted_lens") << map.stats.falloff_slope << " +- "
                                                            << map.stats.falloff_slope_sigma;
  }
  // All scenes share the fisheye's lens model except where they change it.
  EXPECT_LT(builder.tables_built(), static_cast<int>(files.size()));
}

// The scene at the fisheye's full size (corners need its pixels) with the coarse bake,
// and the ideal captures through the lens.
struct FullRig {
  explicit FullRig(const std::string& scene_name)
      : rig([&] {
          SceneOptions scene = load_scene(kScenes / (scene_name + ".toml")).value();
          scene.lighting = {.bounces = 1, .emitter_samples = 2, .hemisphere_samples = 3, .table_hemisphere_samples = 3,
                            .cell_m = 0.5, .table_cell_m = 0.2, .texel_m = 0.01};
          return scene;
        }()) {}
  FisheyeCapture capture(const std::string& tag) const {
    cv::Mat factor;
    cv::merge(std::vector<cv::Mat>(3, rig.fisheye_factor(tag)), factor);
    return FisheyeCapture{rig.fisheye_radiance(tag).mul(factor), rig.fisheye_camera(tag)};
  }
  SimRig rig;
};

// A lamp low on a wall is seen 84° to 87° off the axis, at the rim of the field: its
// corners are found there, to a fraction of a pixel, in both views.
TEST(MapHardCases, TheHorizonLampsCornersAreFoundAtTheRim) {
  const FullRig full("horizon_lamp");
  constexpr double kRimCornerPx = 0.6;  // the falloff's compensation makes the rim's pixels noisier
  for (const std::string tag : {"C1", "C2"}) {
    const FisheyeCamera& camera = full.rig.fisheye_camera(tag);
    const MaskedImage c = FalloffTable(LensFalloff::sato1999(), camera, MapOptions{}.theta_max_deg * std::numbers::pi / 180)
                              .compensate(full.capture(tag).hdr);
    const std::vector<Feature> features = detect_features(c.image, c.mask, MapOptions{});
    for (const EmitterTruth& e : full.rig.scene().emitters()) {
      if (e.name != "horizon") continue;
      for (const Eigen::Vector3d& corner : e.corners) {
        const auto px = camera.project_world(corner);
        ASSERT_TRUE(px);
        double best = std::numeric_limits<double>::infinity();
        for (const Feature& f : features) {
          if (f.kind == FeatureKind::kBlobCorner) best = std::min(best, (f.pixel - *px).norm());
        }
        EXPECT_LT(best, kRimCornerPx) << tag << " corner at " << corner.transpose() << ", θ "
                                      << *camera.theta_of_pixel(*px) * 180 / std::numbers::pi << "°";
      }
    }
  }
}

// Seven identical panels in a row along the baseline, 0.5 m apart as C1 and C2 are: each
// panel's image from C2 is the next one's from C1. Every corner still goes to its own
// panel, at the depth of the ceiling around it.
TEST(MapHardCases, ARowOfIdenticalLampsAlongTheBaselineIsMatchedLampByLamp) {
  const FullRig full("lamp_row");
  MapOptions options;
  options.ground_height_m = full.rig.options().room.min_m[2];
  const RadianceMap map = build_radiance_map(full.capture("C1"), full.capture("C2"), options, LensFalloff::sato1999());
  const Eigen::Vector3d c1 = full.rig.fisheye_camera("C1").pose().position_m;
  constexpr double kLampCornerRel = 0.01;  // the matrix's goal: 1 % of the corner's distance
  int corners = 0;
  for (const EmitterTruth& e : full.rig.scene().emitters()) {
    if (e.kind != "lamp") continue;
    for (const Eigen::Vector3d& corner : e.corners) {
      EXPECT_LT(corner_rel(map, corner, c1), kLampCornerRel) << e.name << " corner at " << corner.transpose();
      ++corners;
    }
  }
  EXPECT_EQ(corners, 28);
  EXPECT_GT(map.stats.matched_by_depth_prior, 0);
}

// A wall lamp on the C1–C2 baseline: the two views' rays are 0.6° apart and give it no
// depth, which the map says by name; a third view off the baseline places it.
TEST(MapHardCases, ALampOnTheBaselineIsPlacedFromAThirdView) {
  const FullRig full("baseline_lamp");
  MapOptions options;
  options.ground_height_m = full.rig.options().room.min_m[2];
  const Eigen::Vector3d c1 = full.rig.fisheye_camera("C1").pose().position_m;
  const auto worst_corner_rel = [&](const RadianceMap& map) {
    double worst = 0;
    for (const EmitterTruth& e : full.rig.scene().emitters()) {
      if (e.name != "baseline") continue;
      for (const Eigen::Vector3d& corner : e.corners) {
        worst = std::max(worst, corner_rel(map, corner, c1));
      }
    }
    return worst;
  };
  constexpr double kLampCornerRel = 0.01;  // the matrix's goal
  RadianceMapBuilder builder(LensFalloff::sato1999());
  const RadianceMap two = builder.build(full.capture("C1"), full.capture("C2"), options);
  EXPECT_GE(two.stats.bright_blobs_near_baseline, 1);
  EXPECT_TRUE(two.stats.warned(map_warning::kBlobNearBaseline));
  EXPECT_GT(worst_corner_rel(two), kLampCornerRel);

  const std::vector<FisheyeCapture> third = {full.capture("C3")};
  const RadianceMap three = builder.build(full.capture("C1"), full.capture("C2"), options, nullptr, third);
  EXPECT_EQ(three.stats.blobs_by_extra_view, two.stats.bright_blobs_near_baseline);
  EXPECT_FALSE(three.stats.warned(map_warning::kBlobNearBaseline));
  EXPECT_LT(worst_corner_rel(three), kLampCornerRel);
  // The mesh is the two views' still: only the lamp comes from the third.
  EXPECT_EQ(three.stats.points, two.stats.points);
}

}  // namespace
}  // namespace omnilux
