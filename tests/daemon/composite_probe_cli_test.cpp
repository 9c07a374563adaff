// `omnilux composite` and `omnilux probe` end to end on a small simulated recording of
// the lab (omnilux sim at 1/4 size: a 320 x 240 viewport, 256 x 256 fisheye brackets),
// its radiance map (omnilux map), the sim's true viewport camera and a config with two
// objects: what they write, the truth metrics, and one-line errors for bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/exr_io.h"
#include "pipeline/calibration/tsai_camera.h"
#include "sim/rig_cameras.h"
#include "sim/scene_loader.h"
#include "tests/daemon/cli_run.h"
#include "tests/drivers/recording_fixture.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using omnilux::testing::TempDir;
using testing_cli::CliRun;
using testing_cli::run;

// A quarter of the lab's image sizes: enough fisheye pixels (256 x 256) for a map, a
// viewport (320 x 240) whose truth render stays short.
constexpr const char* kSize = "0.25";

std::string config_text(const fs::path& recording, const fs::path& camera, int dome_frequency) {
  const SceneOptions scene = scaled_scene(builtin_lab_scene(), std::stod(kSize));
  std::ostringstream t;
  t << "[[cameras]]\nname = \"viewport\"\nrole = \"viewport\"\ndriver = \"replay\"\ndevice = \"" << recording.string()
    << "\"\nwidth = " << scene.viewport.width << "\nheight = " << scene.viewport.height << "\nintrinsics_file = \""
    << camera.string() << "\"\n\n"
    << "[[cameras]]\nname = \"fisheye\"\nrole = \"fisheye\"\ndriver = \"replay\"\ndevice = \"" << recording.string()
    << "\"\nwidth = " << scene.fisheye.width << "\nheight = " << scene.fisheye.height
    << "\nexposures_us = [250.0, 1000.0, 4000.0, 16000.0, 64000.0]\n\n"
    << "[[cameras.positions]]\ntag = \"C1\"\nposition_m = [-0.25, 0.30, 0.05]\n\n"
    << "[[cameras.positions]]\ntag = \"C2\"\nposition_m = [0.25, 0.30, 0.05]\n\n"
    << "[[objects]]\nname = \"shiny-sphere\"\nprimitive = \"sphere\"\nposition_m = [-0.06, 0.0, 0.04]\n"
    << "scale_m = 0.04\nkd = [0.05, 0.05, 0.05]\nks = [0.9, 0.9, 0.9]\nsigma = 0.05\n\n"
    << "[[objects]]\nname = \"matte-cube\"\nprimitive = \"cube\"\nposition_m = [0.07, 0.02, 0.03]\n"
    << "rotation_deg = [0.0, 0.0, 30.0]\nscale_m = 0.03\nkd = [0.7, 0.25, 0.2]\n\n"
    << "[render]\ndome_frequency = " << dome_frequency << "\n";
  return t.str();
}

// One recording, map, camera and config for every test of the suite.
class CompositeProbeCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::make_unique<TempDir>("composite-probe-cli");
    fs::create_directories(dir_->path());
    const CliRun sim = run({"sim", "--size", kSize, "--frames", "1", "--out", recording().string()});
    ASSERT_EQ(sim.status, 0) << sim.err;
    const CliRun map = run({"map", "--recording", recording().string(), "--out", map_dir().string(), "--response",
                            "recover", "--no-debug"});
    ASSERT_EQ(map.status, 0) << map.err << map.out;
    const SceneOptions scene = scaled_scene(builtin_lab_scene(), std::stod(kSize));
    ASSERT_TRUE(save_tsai_camera(camera().string(), sim_viewport_camera(scene.viewport)).ok());
    std::ofstream(config()) << config_text(recording(), camera(), 8);
  }
  static void TearDownTestSuite() { dir_.reset(); }

  static fs::path path(const std::string& name) { return dir_->path() / name; }
  static fs::path recording() { return path("lab"); }
  static fs::path map_dir() { return path("radiance_map"); }
  static fs::path camera() { return path("viewport.json"); }
  static fs::path config() { return path("rig.toml"); }

  static std::unique_ptr<TempDir> dir_;
};
std::unique_ptr<TempDir> CompositeProbeCli::dir_;

bool one_line(const std::string& s) { return std::count(s.begin(), s.end(), '\n') == 1; }

TEST_F(CompositeProbeCli, CompositesAFrameAndMeasuresItAgainstTheTruth) {
  const fs::path out = path("composite.png"), truth = path("truth.png"), layers = path("layers.exr");
  const CliRun r = run({"composite", "--recording", recording().string(), "--map", map_dir().string(), "--config",
                        config().string(), "--out", out.string(), "--layers", layers.string(), "--truth",
                        "--truth-out", truth.string()});
  ASSERT_EQ(r.status, 0) << r.err << r.out;
  const cv::Mat composite = cv::imread(out.string()), truth_composite = cv::imread(truth.string());
  ASSERT_FALSE(composite.empty());
  ASSERT_FALSE(truth_composite.empty());
  EXPECT_EQ(composite.size(), cv::Size(320, 240));
  EXPECT_EQ(truth_composite.size(), composite.size());
  EXPECT_TRUE(fs::exists(layers));
  EXPECT_NE(r.out.find("photometric link (calibration frame): board white"), std::string::npos) << r.out;
  // "truth FILE: N object pixels, T s; psnr_object_db X (N pixels), psnr_shadow_db Y ..."
  const std::size_t at = r.out.find("psnr_object_db ");
  ASSERT_NE(at, std::string::npos) << r.out;
  const double psnr_object = std::stod(r.out.substr(at + 15));
  const std::size_t shadow_at = r.out.find("psnr_shadow_db ");
  ASSERT_NE(shadow_at, std::string::npos) << r.out;
  const double psnr_shadow = std::stod(r.out.substr(shadow_at + 15));
  // Floors under what this quarter-size lab on a nu = 8 dome measures (objects 19 dB,
  // dominated by the mirror sphere's reflections of the lamps; 13 dB when its underside
  // missed the table; shadows 33 dB), well above what a wrong photometric scale, a
  // missing object or a misplaced shadow gives. The renderer's goal (35 dB) is measured
  // by omnilux bench render.
  constexpr double kObjectFloorDb = 15;
  constexpr double kShadowFloorDb = 25;
  EXPECT_GT(psnr_object, kObjectFloorDb) << r.out;
  EXPECT_GT(psnr_shadow, kShadowFloorDb) << r.out;
  // The two composites are of one frame: they differ only about the objects and their
  // soft shadows (six strip lamps: about a sixth of this view).
  cv::Mat diff;
  cv::absdiff(composite, truth_composite, diff);
  constexpr double kObjectsAndShadowsFraction = 0.3;
  EXPECT_LT(cv::countNonZero(diff.reshape(1)), kObjectsAndShadowsFraction * static_cast<double>(diff.total() * 3));
}

TEST_F(CompositeProbeCli, MissingMapExitsTwoNamingIt) {
  const fs::path nowhere = path("no_such_map");
  const CliRun r = run({"composite", "--recording", recording().string(), "--map", nowhere.string(), "--config",
                        config().string(), "--out", path("x.png").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(nowhere.string()), std::string::npos) << r.err;
  EXPECT_TRUE(one_line(r.err)) << r.err;
}

TEST_F(CompositeProbeCli, BadConfigFieldExitsTwoNamingIt) {
  const fs::path bad = path("bad.toml");
  std::ofstream(bad) << config_text(recording(), camera(), 0);
  const CliRun r = run({"composite", "--recording", recording().string(), "--map", map_dir().string(), "--config",
                        bad.string(), "--out", path("x.png").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(bad.string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("dome_frequency"), std::string::npos) << r.err;
  EXPECT_TRUE(one_line(r.err)) << r.err;
}

TEST_F(CompositeProbeCli, MissingTruthSceneExitsTwoNamingIt) {
  const fs::path nowhere = path("no_such_scene.toml");
  const CliRun r = run({"composite", "--recording", recording().string(), "--map", map_dir().string(), "--config",
                        config().string(), "--out", path("x.png").string(), "--truth-scene", nowhere.string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(nowhere.string()), std::string::npos) << r.err;
  EXPECT_TRUE(one_line(r.err)) << r.err;
}

TEST_F(CompositeProbeCli, TruthOutWithoutTruthIsBadUsage) {
  const CliRun r = run({"composite", "--recording", recording().string(), "--map", map_dir().string(), "--config",
                        config().string(), "--out", path("x.png").string(), "--truth-out", path("t.png").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--truth-out"), std::string::npos) << r.err;
  EXPECT_TRUE(one_line(r.err)) << r.err;
}

TEST_F(CompositeProbeCli, ProbeSeesTheLampsAbove) {
  const fs::path out = path("probe.exr"), sh9 = path("probe_sh9.json");
  const CliRun r = run({"probe", "--map", map_dir().string(), "--at", "0,0,0.1", "--out", out.string(), "--width",
                        "64", "--samples", "1", "--sh9", sh9.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  const Result<ExrImage> probe = read_exr(out.string());
  ASSERT_TRUE(probe.ok()) << probe.error().message;
  ASSERT_EQ(probe->bgr.size(), cv::Size(64, 32));
  // Row 0 is straight up (z up, lat-long): the brightest pixel of the upper half is a
  // lamp or the window, far brighter than the median wall (lamps emit 1000 times the
  // light the walls reflect; the map keeps more than 20 times of that after blur).
  cv::Mat upper = probe->bgr(cv::Rect(0, 0, 64, 16)).clone().reshape(1);
  std::vector<float> values(upper.begin<float>(), upper.end<float>());
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2), values.end());
  const float median = values[values.size() / 2];
  double max = 0;
  cv::minMaxLoc(upper, nullptr, &max);
  constexpr double kLampOverWall = 20;
  EXPECT_GT(max, kLampOverWall * median);
  std::ifstream in(sh9);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_FALSE(j.empty());
}

TEST_F(CompositeProbeCli, ProbeWithoutAMapExitsTwoNamingIt) {
  const fs::path nowhere = path("no_such_map");
  const CliRun r = run({"probe", "--map", nowhere.string(), "--at", "0,0,0.1", "--out", path("p.exr").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(nowhere.string()), std::string::npos) << r.err;
  EXPECT_TRUE(one_line(r.err)) << r.err;
}

TEST_F(CompositeProbeCli, ProbeOddWidthExitsTwo) {
  const CliRun r = run({"probe", "--map", map_dir().string(), "--at", "0,0,0.1", "--out", path("p.exr").string(),
                        "--width", "63"});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--width"), std::string::npos) << r.err;
  EXPECT_TRUE(one_line(r.err)) << r.err;
}

}  // namespace
}  // namespace omnilux
