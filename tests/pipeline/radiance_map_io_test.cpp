#include "pipeline/map/radiance_map_io.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "pipeline/map/map_builder.h"
#include "sim/synthetic/map_synthetic.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("omnilux_map_io_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  return dir;
}

RadianceMap built_map() {
  const SyntheticRoom room;
  const FisheyeCamera cam1(FisheyeIntrinsics::equidistant(256, 256, 185), CameraPose::from_config({0.25, 0, 0}, {0, 0, 5}));
  const FisheyeCamera cam2(FisheyeIntrinsics::equidistant(256, 256, 185), CameraPose::from_config({-0.25, 0, 0}, {0, 0, 5}));
  const LensFalloff falloff = LensFalloff::sato1999();
  MapOptions options;
  options.feature_count = 200;
  return build_radiance_map({room.render(cam1, falloff, 0, 1), cam1}, {room.render(cam2, falloff, 0, 2), cam2}, options,
                            falloff);
}

TEST(RadianceMapIo, RoundTrip) {
  const RadianceMap map = built_map();
  ASSERT_GT(map.stats.points, 20);
  const fs::path dir = temp_dir("roundtrip");
  ASSERT_TRUE(save_radiance_map(dir, map).ok());
  EXPECT_TRUE(fs::exists(dir / "mesh.ply"));
  EXPECT_TRUE(fs::exists(dir / "fev1.exr"));
  auto loaded = load_radiance_map(dir);
  ASSERT_TRUE(loaded.ok()) << loaded.error().message;
  const RadianceMap& back = *loaded;
  ASSERT_EQ(back.vertices.size(), map.vertices.size());
  ASSERT_EQ(back.triangles, map.triangles);
  EXPECT_EQ(back.triangle_source, map.triangle_source);
  EXPECT_EQ(back.triangle_confidence, map.triangle_confidence);
  EXPECT_EQ(back.vertex_radiance_rgb, map.vertex_radiance_rgb);
  constexpr double kFloatPositionTol = 1e-6;  // positions are stored as float: 2^-24 of ~5 m
  for (std::size_t i = 0; i < map.vertices.size(); ++i) {
    EXPECT_NEAR((back.vertices[i] - map.vertices[i]).norm(), 0, kFloatPositionTol);
  }
  ASSERT_TRUE(back.fev1 && back.fev2);
  EXPECT_EQ(back.fev1->intrinsics(), map.fev1->intrinsics());
  EXPECT_NEAR((back.fev2->pose().world_from_camera - map.fev2->pose().world_from_camera).norm(), 0, 1e-12);
  EXPECT_EQ(back.fev2->pose().position_m, map.fev2->pose().position_m);
  EXPECT_EQ(cv::norm(back.fev1_radiance, map.fev1_radiance, cv::NORM_INF), 0);  // float EXR: exact
  EXPECT_EQ(cv::norm(back.fev1_mask, map.fev1_mask, cv::NORM_INF), 0);
  EXPECT_EQ(back.stats.points, map.stats.points);
  EXPECT_EQ(back.stats.stage_ms.size(), map.stats.stage_ms.size());
  EXPECT_EQ(back.ground_height_m, map.ground_height_m);
  fs::remove_all(dir);
}

TEST(RadianceMapIo, ClippedPixelsAndTheirFluxRoundTrip) {
  RadianceMap map = built_map();
  map.fev1_clipped = cv::Mat::zeros(map.fev1_radiance.size(), CV_8UC1);
  map.fev1_clipped(cv::Rect(100, 120, 6, 3)).setTo(255);
  map.stats.clipped_flux_share_fev1 = 0.25;
  scale_clipped_radiance(map, {2.5, 2, 1.5});
  const fs::path dir = temp_dir("clipped");
  ASSERT_TRUE(save_radiance_map(dir, map).ok());
  auto loaded = load_radiance_map(dir);
  ASSERT_TRUE(loaded.ok()) << loaded.error().message;
  EXPECT_EQ(cv::norm(loaded->fev1_clipped, map.fev1_clipped, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(loaded->fev1_radiance, map.fev1_radiance, cv::NORM_INF), 0);
  EXPECT_EQ(loaded->stats.clipped_flux_factor, map.stats.clipped_flux_factor);
  EXPECT_EQ(loaded->stats.clipped_flux_share_fev1, 0.25);
  fs::remove_all(dir);
}

// Warnings keep their names through map.json; a map saved when warnings were plain
// strings still loads, its warnings without a name.
TEST(RadianceMapIo, WarningsRoundTripByName) {
  RadianceMap map = built_map();
  map.stats.warnings = {{map_warning::kFewPoints, "few triangulated points (3)"}, {map_warning::kClipped, "FEV1: 1 %"}};
  const fs::path dir = temp_dir("warnings");
  ASSERT_TRUE(save_radiance_map(dir, map).ok());
  auto loaded = load_radiance_map(dir);
  ASSERT_TRUE(loaded.ok()) << loaded.error().message;
  EXPECT_EQ(loaded->stats.warnings, map.stats.warnings);
  EXPECT_TRUE(loaded->stats.warned(map_warning::kClipped));
  EXPECT_FALSE(loaded->stats.warned(map_warning::kFalloffMismatch));

  nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / "map.json"));
  j["stats"]["warnings"] = {"an older warning"};
  std::ofstream(dir / "map.json") << j.dump();
  loaded = load_radiance_map(dir);
  ASSERT_TRUE(loaded.ok()) << loaded.error().message;
  ASSERT_EQ(loaded->stats.warnings.size(), 1u);
  EXPECT_EQ(loaded->stats.warnings.front().message, "an older warning");
  EXPECT_TRUE(loaded->stats.warnings.front().name.empty());

  j["stats"]["warnings"] = {{{"name", 3}}};  // neither a string nor a warning
  std::ofstream(dir / "map.json") << j.dump();
  loaded = load_radiance_map(dir);
  ASSERT_FALSE(loaded.ok());
  EXPECT_NE(loaded.error().message.find("map.json"), std::string::npos) << loaded.error().message;
  fs::remove_all(dir);
}

TEST(RadianceMapIo, BadFoldersNameTheFile) {
  const fs::path missing = temp_dir("missing");
  auto r = load_radiance_map(missing);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kNotFound);

  const RadianceMap map = built_map();
  const fs::path dir = temp_dir("bad");
  ASSERT_TRUE(save_radiance_map(dir, map).ok());
  // A truncated mesh.
  fs::resize_file(dir / "mesh.ply", fs::file_size(dir / "mesh.ply") / 2);
  r = load_radiance_map(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidInput);
  EXPECT_NE(r.error().message.find("mesh.ply"), std::string::npos);
  // A camera with a bad focal length.
  ASSERT_TRUE(save_radiance_map(dir, map).ok());
  nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / "map.json"));
  j["fev1"]["f_px"] = -1;
  std::ofstream(dir / "map.json") << j.dump();
  r = load_radiance_map(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("f_px"), std::string::npos);
  fs::remove_all(dir);
}

// A saved map's numbers pass the same range checks as a config's: the reason names the
// file and the field and says the range, before any of them reaches Embree.
TEST(RadianceMapIo, NumbersOutOfRangeAreRefusedNamingTheField) {
  const RadianceMap map = built_map();
  const fs::path dir = temp_dir("range");
  ASSERT_TRUE(save_radiance_map(dir, map).ok());
  const nlohmann::json saved = nlohmann::json::parse(std::ifstream(dir / "map.json"));
  struct Case {
    const char* what;
    void (*edit)(nlohmann::json&);
    const char* reason;
  };
  const Case cases[] = {
      {"ground far below", [](nlohmann::json& j) { j["ground_height_m"] = 1e300; },
       "map.json: ground_height_m: must be in [-1000, 1000] m, is 1e+300"},
      {"camera far away", [](nlohmann::json& j) { j["fev2"]["position_m"][1] = -5e4; },
       "position_m[1]: must be in [-1000, 1000] m, is -50000"},
      {"image side huge", [](nlohmann::json& j) { j["fev1"]["width"] = 100000; },
       "width: must be in [1, "},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    nlohmann::json j = saved;
    c.edit(j);
    std::ofstream(dir / "map.json") << j.dump();
    const auto r = load_radiance_map(dir);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidInput);
    EXPECT_NE(r.error().message.find(c.reason), std::string::npos) << r.error().message;
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace omnilux
