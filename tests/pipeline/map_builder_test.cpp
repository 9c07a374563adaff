#include "pipeline/map/map_builder.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "pipeline/hdr/hdr_merge.h"
#include "pipeline/map/radiance_texture.h"
#include "sim/synthetic/map_synthetic.h"

namespace omnilux {
namespace {

struct Rig {
  SyntheticRoom room;
  FisheyeCamera cam1{FisheyeIntrinsics::equidistant(512, 512, 185), CameraPose::from_config({0.25, 0.05, 0}, {0, 0, 0})};
  FisheyeCamera cam2{FisheyeIntrinsics::equidistant(512, 512, 185), CameraPose::from_config({-0.25, -0.05, 0}, {0, 0, 0})};
};

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

void expect_all_finite(const RadianceMap& map) {
  for (const auto& v : map.vertices) ASSERT_TRUE(v.allFinite());
  for (const auto& r : map.vertex_radiance_rgb) ASSERT_TRUE(r.allFinite());
  for (float c : map.triangle_confidence) ASSERT_TRUE(c >= 0 && c <= 1);
  EXPECT_TRUE(std::isfinite(map.stats.mean_confidence));
  EXPECT_NO_THROW(map.check_consistent());
}

TEST(MapBuilder, SyntheticRoomIsReconstructed) {
  const Rig rig;
  const LensFalloff falloff = LensFalloff::sato1999();
  // 1% noise: more than a merged HDR bracket has on lit walls.
  constexpr double kNoise = 0.01;
  const FisheyeCapture c1{rig.room.render(rig.cam1, falloff, kNoise, 1), rig.cam1};
  const FisheyeCapture c2{rig.room.render(rig.cam2, falloff, kNoise, 2), rig.cam2};
  MapOptions options;
  options.feature_count = 600;
  MapBuildTrace trace;
  const RadianceMap map = build_radiance_map(c1, c2, options, falloff, &trace);
  expect_all_finite(map);
  const auto& s = map.stats;
  EXPECT_GT(s.features_fev1, 200);
  EXPECT_GT(s.points, 150);
  EXPECT_GT(s.triangles_band, 0);
  EXPECT_GT(s.triangles_ground, 0);
  EXPECT_EQ(s.stage_ms.size(), 5u);

  // Stereo vertices lie on the room's surface: relative to their range from C1.
  std::vector<double> rel;
  const Eigen::Vector3d c1_pos = rig.cam1.pose().position_m;
  for (std::size_t t = 0; t < map.triangles.size(); ++t) {
    if (map.triangle_source[t] != TriangleSource::kStereo) continue;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& v = map.vertices[map.triangles[t][k]];
      rel.push_back(rig.room.surface_distance(v) / (v - c1_pos).norm());
    }
  }
  // The goal for lamp corners and room size is 1–2 %: the median point must be well
  // inside it, and nineteen in twenty within it.
  EXPECT_LT(percentile(rel, 0.5), 0.003);
  EXPECT_LT(percentile(rel, 0.95), 0.02);

  // Every lamp corner is a vertex within 1% of its distance.
  for (const auto& corner : rig.room.lamp_corners()) {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& v : map.vertices) best = std::min(best, (v - corner).norm());
    EXPECT_LT(best / (corner - c1_pos).norm(), 0.01) << corner.transpose();
  }

  // The texture is the room's radiance (the falloff undone) where FEV1 sees it, and the
  // two views agree on it.
  EXPECT_GT(s.mean_confidence, 0.8);
  const Eigen::Vector3d up(0.1, 0.1, 1.0);
  const auto seen = map.environment_radiance(up);
  ASSERT_TRUE(seen);
  const Ray r{c1_pos, up.normalized()};
  const cv::Vec3f truth = rig.room.radiance_at(r.at(rig.room.hit_distance(r)));
  // 1% noise, bilinear sampling across a checker edge at worst: a tenth.
  EXPECT_NEAR((*seen)[1], truth[1], 0.1 * truth[1]);
}

TEST(MapBuilder, WhatFev1DoesNotSeeTakesTheWallsAboveIt) {
  const Rig rig;
  const LensFalloff falloff = LensFalloff::sato1999();
  const FisheyeCapture c1{rig.room.render(rig.cam1, falloff, 0.0, 1), rig.cam1};
  const FisheyeCapture c2{rig.room.render(rig.cam2, falloff, 0.0, 2), rig.cam2};
  MapOptions options;
  options.feature_count = 600;
  const RadianceMap map = build_radiance_map(c1, c2, options, falloff);
  std::vector<double> seen;
  std::vector<std::size_t> unseen;
  for (std::size_t i = 0; i < map.vertices.size(); ++i) {
    if (map.radiance_at(map.vertices[i])) {
      seen.push_back(luminance(map.vertex_radiance_rgb[i]));
    } else {
      unseen.push_back(i);
    }
  }
  ASSERT_FALSE(unseen.empty());  // the ground below the horizon at least
  const double bright = kFillBrightFactor * percentile(seen, 0.5);
  const double darkest = percentile(seen, 0.0);
  for (std::size_t i : unseen) {
    const double y = luminance(map.vertex_radiance_rgb[i]);
    // Not black (as it was), and no lamp: within the seen walls' range.
    EXPECT_GE(y, darkest) << i;
    EXPECT_LE(y, bright) << i;
  }
}

TEST(MapBuilder, FeaturelessImagesDegradeToGroundAndEnvironment) {
  const Rig rig;
  cv::Mat flat(512, 512, CV_32FC3, cv::Scalar::all(0.5));
  const FisheyeCapture c1{flat, rig.cam1};
  const FisheyeCapture c2{flat.clone(), rig.cam2};
  const RadianceMap map = build_radiance_map(c1, c2, MapOptions{}, LensFalloff::none());
  expect_all_finite(map);
  EXPECT_EQ(map.stats.points, 0);
  EXPECT_FALSE(map.stats.warnings.empty());
  EXPECT_GT(map.stats.triangles_ground, 0);
  EXPECT_TRUE(map.environment_radiance({0, 0, 1}));
}

TEST(MapBuilder, BlackAndNonFiniteImagesNeverGiveNaN) {
  const Rig rig;
  cv::Mat black(512, 512, CV_32FC3, cv::Scalar::all(0));
  cv::Mat broken = rig.room.render(rig.cam2, LensFalloff::sato1999(), 0, 0);
  broken(cv::Rect(100, 100, 200, 200)).setTo(cv::Scalar::all(std::nan("")));
  const RadianceMap map = build_radiance_map({black, rig.cam1}, {broken, rig.cam2}, MapOptions{}, LensFalloff::sato1999());
  expect_all_finite(map);
}

TEST(MapBuilder, SaturatedImagesNeverGiveNaN) {
  const Rig rig;
  // A merge whose every pixel clipped: one value everywhere, near the float range, which
  // the falloff compensation would overflow to infinity at the rim.
  cv::Mat clipped(512, 512, CV_32FC3, cv::Scalar::all(1e38));
  const RadianceMap flat = build_radiance_map({clipped, rig.cam1}, {clipped.clone(), rig.cam2}, MapOptions{},
                                              LensFalloff::sato1999());
  expect_all_finite(flat);
  EXPECT_EQ(flat.stats.points, 0);
  // A room whose walls clipped at the dark cells' level: plateaus, one bright blob
  // covering most of the image, edges only where the dark cells are.
  cv::Mat room1 = rig.room.render(rig.cam1, LensFalloff::sato1999(), 0, 0);
  cv::Mat room2 = rig.room.render(rig.cam2, LensFalloff::sato1999(), 0, 0);
  cv::min(room1, 0.1, room1);
  cv::min(room2, 0.1, room2);
  const RadianceMap map = build_radiance_map({room1, rig.cam1}, {room2, rig.cam2}, MapOptions{}, LensFalloff::sato1999());
  expect_all_finite(map);
}

// The pixels a merge flagged clipped (its lamps, as a bracket too long for them leaves
// them): counted over the field, warned of, and not taken as two views agreeing. The
// synthetic room's lamps are brighter than this, its walls far dimmer.
constexpr double kLampLevel = 20;
// The synthetic room's ceiling reflects about this much; a lamp painted over in it gets
// a margin of this many pixels beyond its corners.
constexpr double kCeilingLevel = 0.5;
constexpr int kLampPaintMarginPx = 3;
// A lens falling off beyond the model as exp(a θ²): a = -0.2 per rad² is 32 % darker at
// 80° off the axis (the vignetted_lens scene's 1 - 0.5 ρ² - 0.3 ρ⁴ is -0.2 near the axis).
constexpr double kExtraFalloff = -0.2;
// The slope within three of its standard errors, plus what bilinear texture sampling at
// two different scales leaves of a bias.
constexpr double kSlopeSigmas = 3;
constexpr double kSlopeBias = 0.01;

TEST(MapBuilder, ClippedPixelsAreCountedWarnedOfAndNotTrusted) {
  const Rig rig;
  const LensFalloff falloff = LensFalloff::sato1999();
  const cv::Mat hdr1 = rig.room.render(rig.cam1, falloff, 0, 1), hdr2 = rig.room.render(rig.cam2, falloff, 0, 2);
  const auto flags_of = [](const cv::Mat& hdr) {
    cv::Mat green, flags;
    cv::extractChannel(hdr, green, 1);
    cv::compare(green, kLampLevel, flags, cv::CMP_GT);
    return cv::Mat(flags & kHdrClipped);
  };
  const cv::Mat flags1 = flags_of(hdr1);
  ASSERT_GT(cv::countNonZero(flags1), 0);
  const RadianceMap plain = build_radiance_map({hdr1, rig.cam1}, {hdr2, rig.cam2}, MapOptions{}, falloff);
  const RadianceMap flagged =
      build_radiance_map({hdr1, rig.cam1, flags1}, {hdr2, rig.cam2, flags_of(hdr2)}, MapOptions{}, falloff);
  expect_all_finite(flagged);
  const auto saturation_warnings = [](const RadianceMap& map) {
    std::vector<std::string> found;
    for (const auto& w : map.stats.warnings) {
      if (w.name == map_warning::kClipped) found.push_back(w.message);
    }
    return found;
  };
  EXPECT_EQ(plain.stats.clipped_fraction_fev1, 0);
  EXPECT_TRUE(saturation_warnings(plain).empty());
  // The lamps are all inside the field, so the fraction is of the field's pixels.
  const RadianceMap full = build_radiance_map({hdr1, rig.cam1, flags1}, {hdr2, rig.cam2}, MapOptions{}, falloff);
  EXPECT_NEAR(flagged.stats.clipped_fraction_fev1, double(cv::countNonZero(flags1)) / cv::countNonZero(flagged.fev1_mask),
              1e-12);
  EXPECT_GT(flagged.stats.clipped_fraction_fev2, 0);
  EXPECT_EQ(full.stats.clipped_fraction_fev2, 0);
  const std::vector<std::string> warned = saturation_warnings(flagged);
  ASSERT_EQ(warned.size(), 2u);
  EXPECT_EQ(warned[0].rfind("FEV1", 0), 0u) << warned[0];
  EXPECT_EQ(warned[1].rfind("FEV2", 0), 0u) << warned[1];
  // The same mesh, its lamp triangles no longer vouched for by FEV2.
  ASSERT_EQ(flagged.triangles, plain.triangles);
  int lowered = 0;
  for (std::size_t t = 0; t < plain.triangles.size(); ++t) {
    EXPECT_LE(flagged.triangle_confidence[t], plain.triangle_confidence[t]);
    lowered += flagged.triangle_confidence[t] < plain.triangle_confidence[t];
  }
  EXPECT_GT(lowered, 0);
  EXPECT_LT(flagged.stats.mean_confidence, plain.stats.mean_confidence);
}

// A lamp FEV2 does not see (painted over in its image) has no stereo point: counted
// and warned of, where the room seen whole triangulates its one lamp.
TEST(MapBuilder, ALampOnlyFev1SeesIsWarnedOf) {
  const Rig rig;
  const LensFalloff falloff = LensFalloff::sato1999();
  const cv::Mat hdr1 = rig.room.render(rig.cam1, falloff, 0, 1), hdr2 = rig.room.render(rig.cam2, falloff, 0, 2);
  const RadianceMap whole = build_radiance_map({hdr1, rig.cam1}, {hdr2, rig.cam2}, MapOptions{}, falloff);
  EXPECT_EQ(whole.stats.bright_blobs_fev1, 1);
  EXPECT_EQ(whole.stats.bright_blobs_untriangulated, 0);

  cv::Mat hidden = hdr2.clone();
  std::vector<cv::Point> outline;
  for (const auto& corner : rig.room.lamp_corners()) {
    const auto px = rig.cam2.project_world(corner);
    ASSERT_TRUE(px);
    outline.emplace_back(static_cast<int>(std::lround(px->x())), static_cast<int>(std::lround(px->y())));
  }
  cv::Mat region(hidden.size(), CV_8UC1, cv::Scalar(0));
  cv::fillConvexPoly(region, outline, cv::Scalar(255));
  cv::dilate(region, region, cv::Mat(), cv::Point(-1, -1), kLampPaintMarginPx);
  hidden.setTo(cv::Scalar::all(kCeilingLevel), region);
  const RadianceMap map = build_radiance_map({hdr1, rig.cam1}, {hidden, rig.cam2}, MapOptions{}, falloff);
  expect_all_finite(map);
  EXPECT_EQ(map.stats.bright_blobs_fev1, 1);
  EXPECT_EQ(map.stats.bright_blobs_untriangulated, 1);
  EXPECT_TRUE(std::any_of(map.stats.warnings.begin(), map.stats.warnings.end(), [](const MapWarning& w) {
    return w.name == map_warning::kUntriangulatedBlobs && w.message.rfind("1 of 1 bright blobs", 0) == 0;
  }));
}

// The falloff check: the room through a lens that falls off as exp(a θ²) beyond the
// model gives slope a; the model that fits gives none and no warning.
TEST(MapBuilder, TheFalloffCheckMeasuresALensTheModelDoesNotFit) {
  const Rig rig;
  const LensFalloff falloff = LensFalloff::sato1999();
  constexpr double kNoise = 0.01;
  const cv::Mat hdr1 = rig.room.render(rig.cam1, falloff, kNoise, 1), hdr2 = rig.room.render(rig.cam2, falloff, kNoise, 2);
  const RadianceMap fits = build_radiance_map({hdr1, rig.cam1}, {hdr2, rig.cam2}, MapOptions{}, falloff);
  ASSERT_GT(fits.stats.falloff_slope_sigma, 0);
  EXPECT_LT(std::abs(fits.stats.falloff_slope), kSlopeSigmas * fits.stats.falloff_slope_sigma + kSlopeBias);
  const auto falloff_warned = [](const RadianceMap& map) { return map.stats.warned(map_warning::kFalloffMismatch); };
  EXPECT_FALSE(falloff_warned(fits));

  const auto vignetted = [](const cv::Mat& hdr, const FisheyeCamera& cam) {
    cv::Mat out = hdr.clone();
    for (int y = 0; y < out.rows; ++y) {
      for (int x = 0; x < out.cols; ++x) {
        const auto theta = cam.theta_of_pixel(Eigen::Vector2d(x, y));
        if (theta) out.at<cv::Vec3f>(y, x) *= static_cast<float>(std::exp(kExtraFalloff * *theta * *theta));
      }
    }
    return out;
  };
  MapOptions check_only;
  check_only.falloff_fit = FalloffFit::kOff;
  const cv::Mat lens1 = vignetted(hdr1, rig.cam1), lens2 = vignetted(hdr2, rig.cam2);
  const RadianceMap lens = build_radiance_map({lens1, rig.cam1}, {lens2, rig.cam2}, check_only, falloff);
  ASSERT_GT(lens.stats.falloff_slope_sigma, 0);
  EXPECT_NEAR(lens.stats.falloff_slope, kExtraFalloff, kSlopeSigmas * lens.stats.falloff_slope_sigma + kSlopeBias);
  EXPECT_TRUE(falloff_warned(lens));
  EXPECT_TRUE(lens.falloff_correction.empty());

  // By default the mismatch is fitted and corrected: the lens's exp(a θ²) is found, what
  // is left passes the check, and the map's radiance is that of the lens that fits.
  const RadianceMap corrected = build_radiance_map({lens1, rig.cam1}, {lens2, rig.cam2}, MapOptions{}, falloff);
  ASSERT_FALSE(corrected.falloff_correction.empty());
  EXPECT_TRUE(corrected.stats.warned(map_warning::kFalloffFitted));
  EXPECT_FALSE(falloff_warned(corrected));
  EXPECT_EQ(corrected.stats.falloff_slope, lens.stats.falloff_slope) << "the model's check is kept";
  EXPECT_LT(std::abs(corrected.stats.falloff_residual_slope),
            kSlopeSigmas * corrected.stats.falloff_residual_sigma + kSlopeBias);
  // The fitted factor against the lens's own, up to where the room's mesh reaches.
  constexpr double kFactorRelTol = 0.05;  // the fit's noise over a few hundred mesh samples
  for (double deg : {30.0, 60.0, 75.0}) {
    const double theta = deg * std::numbers::pi / 180;
    EXPECT_NEAR(corrected.falloff_correction.factor(theta) / std::exp(kExtraFalloff * theta * theta), 1, kFactorRelTol)
        << deg << "°";
  }
  const double scale = cv::mean(fits.fev1_radiance, fits.fev1_mask)[1] / cv::mean(corrected.fev1_radiance, fits.fev1_mask)[1];
  EXPECT_NEAR(scale, 1, kFactorRelTol) << "the corrected radiance is the fitting lens's";
  // Never applied when asked not to, always when asked to.
  MapOptions always;
  always.falloff_fit = FalloffFit::kAlways;
  EXPECT_FALSE(build_radiance_map({hdr1, rig.cam1}, {hdr2, rig.cam2}, always, falloff).falloff_correction.empty());
}

TEST(MapBuilder, ZeroBaselineGivesParallelRaysAndNoPoints) {
  const Rig rig;
  // Both captures at C1: every pair of rays through the same point is parallel.
  const cv::Mat image = rig.room.render(rig.cam1, LensFalloff::sato1999(), 0.01, 3);
  const cv::Mat image2 = rig.room.render(rig.cam1, LensFalloff::sato1999(), 0.01, 4);
  const RadianceMap map = build_radiance_map({image, rig.cam1}, {image2, rig.cam1}, MapOptions{}, LensFalloff::sato1999());
  expect_all_finite(map);
  EXPECT_EQ(map.stats.points, 0);
  EXPECT_GT(map.stats.rejected_parallel, 0);
  EXPECT_FALSE(map.stats.warnings.empty());
  EXPECT_GT(map.stats.triangles_ground, 0);
}

TEST(MapBuilder, BaselineAlongTheAxisTriangulatesOnlyOffTheAxis) {
  const Rig rig;
  // C2 straight above C1: rays near the zenith are nearly parallel to the baseline, so
  // points there must be rejected, not placed at absurd distances.
  const FisheyeCamera above(rig.cam1.intrinsics(), CameraPose::from_config({0.25, 0.05, 0.4}, {0, 0, 0}));
  const cv::Mat i1 = rig.room.render(rig.cam1, LensFalloff::sato1999(), 0.005, 5);
  const cv::Mat i2 = rig.room.render(above, LensFalloff::sato1999(), 0.005, 6);
  const RadianceMap map = build_radiance_map({i1, rig.cam1}, {i2, above}, MapOptions{}, LensFalloff::sato1999());
  expect_all_finite(map);
  // Every vertex stays within the room (with a margin for the band and the ground).
  constexpr double kRoomMargin = 1.0;  // metres: the ground closure reaches a little past the walls
  for (const auto& v : map.vertices) {
    EXPECT_LT((v - rig.cam1.pose().position_m).norm(), (rig.room.max_m - rig.room.min_m).norm() + kRoomMargin);
  }
}

void expect_same_map(const RadianceMap& a, const RadianceMap& b) {
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  for (std::size_t i = 0; i < a.vertices.size(); ++i) EXPECT_EQ(a.vertices[i], b.vertices[i]) << i;
  EXPECT_EQ(a.triangles, b.triangles);
  EXPECT_EQ(a.vertex_radiance_rgb, b.vertex_radiance_rgb);
  EXPECT_EQ(a.triangle_confidence, b.triangle_confidence);
  EXPECT_EQ(cv::norm(a.fev1_radiance, b.fev1_radiance, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.fev1_mask, b.fev1_mask, cv::NORM_INF), 0.0);
}

// The daemon keeps one builder: its lens tables, built on the first map, give later maps
// bit for bit what a fresh build gives, on other images too.
TEST(MapBuilder, KeptLensTablesGiveTheMapsOfFreshBuilds) {
  const Rig rig;
  const LensFalloff falloff = LensFalloff::sato1999();
  RadianceMapBuilder builder(falloff);
  MapOptions options;
  options.feature_count = 300;
  for (unsigned seed : {11u, 21u}) {
    const FisheyeCapture c1{rig.room.render(rig.cam1, falloff, 0.01, seed), rig.cam1};
    const FisheyeCapture c2{rig.room.render(rig.cam2, falloff, 0.01, seed + 1), rig.cam2};
    const RadianceMap kept = builder.build(c1, c2, options);
    const RadianceMap fresh = build_radiance_map(c1, c2, options, falloff);
    EXPECT_GT(kept.stats.points, 0);
    expect_same_map(kept, fresh);
  }
  // Both cameras share one lens: one table so far; another θ_max needs another.
  EXPECT_EQ(builder.tables_built(), 1);
  options.theta_max_deg = 80;
  const cv::Mat i1 = rig.room.render(rig.cam1, falloff, 0.01, 31);
  const cv::Mat i2 = rig.room.render(rig.cam2, falloff, 0.01, 32);
  expect_same_map(builder.build({i1, rig.cam1}, {i2, rig.cam2}, options),
                  build_radiance_map({i1, rig.cam1}, {i2, rig.cam2}, options, falloff));
  EXPECT_EQ(builder.tables_built(), 2);
}

// Non-finite pixels change the mask: the kept search mask must not be used for them.
TEST(MapBuilder, KeptLensTablesFollowMasksOfBrokenMerges) {
  const Rig rig;
  const LensFalloff falloff = LensFalloff::sato1999();
  RadianceMapBuilder builder(falloff);
  cv::Mat i1 = rig.room.render(rig.cam1, falloff, 0.01, 41);
  cv::Mat i2 = rig.room.render(rig.cam2, falloff, 0.01, 42);
  builder.build({i1, rig.cam1}, {i2, rig.cam2}, MapOptions{});
  i1(cv::Rect(150, 150, 120, 120)).setTo(cv::Scalar::all(std::numeric_limits<float>::infinity()));
  MapBuildTrace trace;
  const RadianceMap kept = builder.build({i1, rig.cam1}, {i2, rig.cam2}, MapOptions{}, &trace);
  expect_same_map(kept, build_radiance_map({i1, rig.cam1}, {i2, rig.cam2}, MapOptions{}, falloff));
  // No feature in or next to the broken square.
  for (const auto& f : trace.features1) {
    EXPECT_FALSE(cv::Rect(145, 145, 130, 130).contains(cv::Point(static_cast<int>(f.pixel.x()), static_cast<int>(f.pixel.y()))))
        << f.pixel.transpose();
  }
}

TEST(MapBuilder, RejectsImagesThatDoNotFitTheirCamera) {
  const Rig rig;
  cv::Mat small(100, 100, CV_32FC3, cv::Scalar::all(1));
  EXPECT_THROW(build_radiance_map({small, rig.cam1}, {small, rig.cam2}, MapOptions{}, LensFalloff::none()), Error);
  const cv::Mat image(512, 512, CV_32FC3, cv::Scalar::all(1));
  EXPECT_THROW(build_radiance_map({image, rig.cam1, cv::Mat(100, 100, CV_8UC1, cv::Scalar(0))}, {image, rig.cam2},
                                  MapOptions{}, LensFalloff::none()),
               Error);
}

}  // namespace
}  // namespace omnilux
