// The scene files: the lab file is the default lab and the built-in copy, every file in
// config/scenes/ parses, prints back equal and renders, and a wrong key is reported at
// its line.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "sim/scene_loader.h"
#include "sim/sim_rig.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

const fs::path kScenes = fs::path(OMNILUX_SOURCE_DIR) / "config" / "scenes";

std::vector<fs::path> scene_files() {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(kScenes)) {
    if (e.path().extension() == ".toml") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

TEST(SceneFiles, LabFileIsTheDefaultLabAndTheBuiltInCopy) {
  Result<SceneOptions> lab = load_scene(kScenes / "lab.toml");
  ASSERT_TRUE(lab) << lab.error().message;
  EXPECT_EQ(scene_to_toml(*lab), scene_to_toml(SceneOptions{}));
  EXPECT_EQ(*lab, SceneOptions{});
  EXPECT_EQ(builtin_lab_scene(), *lab);
  std::ifstream in(kScenes / "lab.toml", std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  EXPECT_EQ(builtin_lab_scene_text(), text.str()) << "rebuild: the binary embeds config/scenes/lab.toml";
}

TEST(SceneFiles, TheHardCasesAreAllThere) {
  std::set<std::string> names;
  for (const fs::path& f : scene_files()) names.insert(f.stem().string());
  for (const char* name : {"lab", "horizon_lamp", "baseline_lamp", "saturated_window", "dark_room", "lamp_row",
                           "featureless_ceiling", "vignetted_lens", "courtyard"}) {
    EXPECT_TRUE(names.count(name)) << name;
  }
}

TEST(SceneFiles, EveryFileParsesAndPrintsBackEqual) {
  for (const fs::path& f : scene_files()) {
    Result<SceneOptions> scene = load_scene(f);
    ASSERT_TRUE(scene) << scene.error().message;
    EXPECT_EQ(scene->name, f.stem().string()) << f;
    const SceneLoad again = parse_scene(scene_to_toml(*scene), "printed");
    ASSERT_TRUE(again.ok()) << again.report();
    EXPECT_EQ(*again.scene, *scene) << f;
  }
}

TEST(SceneFiles, EmptyListsPrintBackEmpty) {
  SceneOptions scene;
  scene.lamps.clear();
  scene.objects.clear();
  const SceneLoad again = parse_scene(scene_to_toml(scene), "printed");
  ASSERT_TRUE(again.ok()) << again.report();
  EXPECT_TRUE(again.scene->lamps.empty());
  EXPECT_TRUE(again.scene->objects.empty());
  EXPECT_FALSE(again.scene->windows.empty());
}

TEST(SceneFiles, ProblemsAreReportedAtTheirLine) {
  const SceneLoad load = parse_scene(
      "name = \"bad\"\n"
      "\n"
      "[room]\n"
      "wals = \"plain\"\n"
      "[[lamps]]\n"
      "name = \"a\"\n"
      "size_m = [1.0, 2.0, 3.0]\n"
      "[fisheye]\n"
      "exposures_us = [100.0, 50.0]\n",
      "bad.toml");
  ASSERT_FALSE(load.ok());
  const std::string report = load.report();
  EXPECT_NE(report.find("bad.toml:4:1: room.wals: unknown key, did you mean 'walls'?"), std::string::npos) << report;
  EXPECT_NE(report.find("bad.toml:7:10: lamps[0].size_m: must be an array of 2 numbers, not 3"), std::string::npos)
      << report;

  // Range checks run once the types are right, and point at the key.
  const SceneLoad range = parse_scene("[fisheye]\nexposures_us = [100.0, 50.0]\ngamma = 9.0\n", "range.toml");
  ASSERT_FALSE(range.ok());
  const std::string r = range.report();
  EXPECT_NE(r.find("range.toml:2:16: fisheye.exposures_us: must be strictly increasing"), std::string::npos) << r;
  EXPECT_NE(r.find("range.toml:3:9: fisheye.gamma: must be in [0.2, 5]"), std::string::npos) << r;
}

// Every number of a scene passes the ranges of core/checks.h: the reason says the range and
// the value, and names the element of an array.
TEST(SceneFiles, NumbersOutOfRangeNameTheRangeAndTheElement) {
  const SceneLoad load = parse_scene(
      "[viewport]\n"
      "pixel_size_mm = [0.01, -1.0]\n"
      "frame_rate_hz = 1e9\n"
      "kappa1_per_mm2 = 50.0\n"
      "[fisheye]\n"
      "distortion = [0.0, 1e300]\n"
      "exposures_us = [100.0, 1e12]\n",
      "range.toml");
  ASSERT_FALSE(load.ok());
  const std::string r = load.report();
  EXPECT_NE(r.find("range.toml:2:17: viewport.pixel_size_mm[1]: must be in (0, 1] mm, is -1"), std::string::npos) << r;
  EXPECT_NE(r.find("viewport.frame_rate_hz: must be in (0, 1000] Hz, is 1e+09"), std::string::npos) << r;
  EXPECT_NE(r.find("viewport.kappa1_per_mm2: must be in [-1, 1] /mm², is 50"), std::string::npos) << r;
  EXPECT_NE(r.find("fisheye.distortion[1]: must be in [-10, 10], is 1e+300"), std::string::npos) << r;
  EXPECT_NE(r.find("fisheye.exposures_us[1]: must be in (0, 1e+08] µs, is 1e+12"), std::string::npos) << r;
}

TEST(SceneFiles, AMissingFileIsNotFound) {
  Result<SceneOptions> scene = load_scene(kScenes / "no_such_scene.toml");
  ASSERT_FALSE(scene);
  EXPECT_EQ(scene.error().code, ErrorCode::kNotFound);
}

// Every scene renders: at a sixteenth of the pixels per axis and a coarse bake, each
// camera's image has light in it and nothing that is not a number.
TEST(SceneFiles, EverySceneRendersAtASmallSize) {
  for (const fs::path& f : scene_files()) {
    Result<SceneOptions> loaded = load_scene(f);
    ASSERT_TRUE(loaded) << loaded.error().message;
    SceneOptions scene = scaled_scene(*loaded, 1.0 / 16);
    scene.lighting.cell_m = std::max(scene.lighting.cell_m, 0.5);
    scene.lighting.table_cell_m = 0.2;
    scene.lighting.hemisphere_samples = 3;
    scene.lighting.table_hemisphere_samples = 3;
    scene.lighting.texel_m = 0.02;
    const SimRig rig(scene);
    auto check = [&](const cv::Mat& radiance, const std::string& what) {
      EXPECT_TRUE(cv::checkRange(radiance)) << f.stem() << " " << what;
      double lo = 0, hi = 0;
      cv::minMaxLoc(radiance.reshape(1), &lo, &hi);
      EXPECT_GE(lo, 0.0) << f.stem() << " " << what;
      EXPECT_GT(hi, 0.0) << f.stem() << " " << what;
    };
    check(rig.viewport_radiance(false), "viewport");
    check(rig.viewport_radiance(true), "calibration");
    for (const std::string& tag : rig.position_tags()) {
      check(rig.fisheye_radiance(tag), "fisheye " + tag);
      const cv::Mat frame = rig.fisheye_frame(tag, 0, {scene.fisheye.min_exposure_us, scene.fisheye.gain});
      EXPECT_EQ(frame.cols, scene.fisheye.width) << f.stem();
    }
  }
}

// docs/reference.md's scene keys are the generated ones (`omnilux sim --reference`).
TEST(SceneFiles, ReferenceSceneKeysAreTheGeneratedOnes) {
  std::ifstream in(fs::path(OMNILUX_SOURCE_DIR) / "docs" / "reference.md");
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_NE(text.str().find("## Scene keys"), std::string::npos);
  EXPECT_NE(text.str().find(scene_reference_markdown()), std::string::npos)
      << "docs/reference.md's scene keys differ from `omnilux sim --reference`; run scripts/update-docs";
  for (const auto& row : scene_reference()) {
    EXPECT_FALSE(row.doc.empty()) << row.key;
  }
}

}  // namespace
}  // namespace omnilux
