// The main job end to end: `omnilux sim` renders the default lab (at half size, to keep
// the test short), and `omnilux run --frames N` runs the daemon of
// config/examples/lab-replay.toml on it as a process — calibration from the board,
// HDR merge, stereo map, layers, live composite — and leaves its outputs: the
// composites, the saved state with the radiance map's debug images, and report.json.
// The daemon's layers composite a recorded frame close to the sim's truth.
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "app/frame_convert.h"
#include "config/loader.h"
#include "drivers/recording.h"
#include "render/composite_metrics.h"
#include "render/compositor.h"
#include "render/object_mesh.h"
#include "runtime/state_store.h"
#include "sim/rig_cameras.h"
#include "sim/scene_loader.h"
#include "sim/truth_lighting.h"
#include "tests/daemon/child_process.h"
#include "tests/daemon/cli_run.h"
#include "tests/daemon/runtime_fakes.h"

// After Eigen: httplib brings <resolv.h>, whose _res macro breaks Eigen's headers.
#include <httplib.h>

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using testing::Process;
using testing::read_all;

// Image sizes of the half-size recording.
constexpr int kViewportWidth = 640, kViewportHeight = 480, kFisheyeSide = 512;
// Frames composited with the map before the run ends: a few files outputs' worth.
constexpr int kFrames = 20;
constexpr int kDomeFrequency = 8;
// The whole run — start, calibration, a map build and render on a loaded 2-core
// machine, then the frames — ends well within this.
constexpr auto kRunTimeout = 300s;
// SIGTERM must end the service within 2 s (docs/DESIGN.md §5; the unit's TimeoutStopSec is larger).
constexpr auto kStopBudget = 2000ms;
// A restart's start-up build reaches its render within this (capture, calibration,
// merge and map take a few seconds at half size).
constexpr auto kRenderReached = 60000ms;
// The board's dots at half size are about 10 px across: the refined centres reproject
// within a few tenths of a pixel (the full-size calibration reaches ~0.05 px).
constexpr double kMaxCalibrationRmsPx = 0.3;
// The daemon's composite against the truth's must meet the render's goals on the
// default lab (35 dB inside the objects and the shadows, a shadow-ratio MAE of 0.02),
// even on the test's coarser dome (ν = 8 with importance: the lamps are area lights):
// measured 38.4 dB, 54.6 dB and 0.0026. The same layers with the photometric scale 10 %
// off give the objects 32.6 dB (5 %: 36.0 dB).
constexpr double kMinObjectPsnrDb = 35.0;
constexpr double kMinShadowPsnrDb = 35.0;
constexpr double kMaxShadowRatioMae = 0.02;
// The truth's dome of reflected light: the walls' light is smooth and a few hundredths
// of the lamps', so ν = 16 (not the reference 32) changes the truth by far less than the
// floors' margins, at a quarter of the rays.
constexpr int kTruthReflectedFrequency = 16;
// The truth is rendered where the daemon's layers are not empty, grown by this much on
// every side (pixels): the true soft shadow reaches past the coarse one.
constexpr int kTruthMarginPx = 48;

// Replaces `from` in `text` by `to`, every time; fails the test when it is absent, so
// the example config and this test cannot drift apart silently.
void replace_all(std::string& text, const std::string& from, const std::string& to) {
  std::size_t at = text.find(from);
  ASSERT_NE(at, std::string::npos) << "lab-replay.toml no longer has: " << from;
  for (; at != std::string::npos; at = text.find(from, at + to.size())) text.replace(at, from.size(), to);
}

class ReplayDemoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    work_ = fs::temp_directory_path() / ("omnilux-replay-demo-" + std::to_string(::getpid()));
    fs::remove_all(work_);
    fs::create_directories(work_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(work_);
  }
  fs::path work_;
};

TEST_F(ReplayDemoTest, RunsTheExampleConfigOnASimRecordingAndLeavesItsOutputs) {
  const testing_cli::CliRun sim =
      testing_cli::run({"sim", "--size", "0.5", "--frames", "4", "--out", (work_ / "recording").string()});
  ASSERT_EQ(sim.status, 0) << sim.err;

  std::ifstream example(fs::path(OMNILUX_SOURCE_DIR) / "config/examples/lab-replay.toml");
  std::stringstream text;
  text << example.rdbuf();
  std::string config = text.str();
  replace_all(config, "\"../../build/recordings/lab\"", "\"" + (work_ / "recording").string() + "\"");
  replace_all(config, "\"../../build/state/lab-replay\"", "\"" + (work_ / "state").string() + "\"");
  replace_all(config, "\"../../build/out/lab-replay\"", "\"" + (work_ / "out").string() + "\"");
  const int port = testing::free_port();
  replace_all(config, "\"127.0.0.1:8480\"", "\"127.0.0.1:" + std::to_string(port) + "\"");
  replace_all(config, "every_n = 30", "every_n = 10");
  // A coarser dome than the paper's: the layers of the test take seconds, not a minute.
  replace_all(config, "dome_frequency = 14", "dome_frequency = " + std::to_string(kDomeFrequency));
  replace_all(config, "width = 1280\nheight = 960", "width = " + std::to_string(kViewportWidth) +
                                                        "\nheight = " + std::to_string(kViewportHeight));
  replace_all(config, "width = 1024\nheight = 1024", "width = " + std::to_string(kFisheyeSide) +
                                                         "\nheight = " + std::to_string(kFisheyeSide));
  if (::testing::Test::HasFatalFailure()) return;
  const fs::path config_file = work_ / "lab-replay.toml";
  std::ofstream(config_file) << config;

  Process daemon({OMNILUX_BINARY, "run", "--config", config_file.string(), "--frames", std::to_string(kFrames)},
                 work_ / "run.log");
  ASSERT_TRUE(daemon.ok());
  const std::optional<int> exit = daemon.wait_exit(kRunTimeout);
  const std::string log = read_all(work_ / "run.log");
  ASSERT_TRUE(exit) << "still running after " << kRunTimeout.count() << " s\n" << log;
  ASSERT_EQ(*exit, 0) << log;

  // The report on stdout names the last composite, the state and report.json.
  EXPECT_NE(log.find("omnilux run: done"), std::string::npos) << log;
  EXPECT_NE(log.find("  state       " + (work_ / "state" / "generations").string()), std::string::npos) << log;
  const nlohmann::json report = nlohmann::json::parse(read_all(work_ / "state" / "report.json"));
  EXPECT_GE(report["compositor"]["with_layers"].get<int>(), kFrames) << report.dump(2);
  ASSERT_TRUE(report["map"].is_object()) << report.dump(2);
  const nlohmann::json& summary = report["map"]["summary"];
  EXPECT_LT(summary["calibration"]["rms_px"].get<double>(), kMaxCalibrationRmsPx) << summary.dump(2);
  EXPECT_GT(summary["map"]["points"].get<int>(), 0) << summary.dump(2);
  EXPECT_GT(summary["layers"]["object_pixels"].get<int>(), 0) << summary.dump(2);
  for (const float scale : summary["layers"]["photometric_scale"].get<std::vector<float>>()) {
    EXPECT_GT(scale, 0) << summary.dump(2);
  }

  // Composites of the viewport's size, differing from the frames where the objects are.
  std::vector<fs::path> composites;
  for (const auto& e : fs::directory_iterator(work_ / "out")) composites.push_back(e.path());
  ASSERT_FALSE(composites.empty());
  const cv::Mat composite = cv::imread(composites.front().string());
  EXPECT_EQ(composite.cols, kViewportWidth);
  EXPECT_EQ(composite.rows, kViewportHeight);

  // The saved state: what a restart loads, and the debug images.
  const std::vector<StateGeneration> generations = StateStore(work_ / "state").generations();
  ASSERT_EQ(generations.size(), 1u) << log;
  const fs::path& state = generations.front().dir;
  for (const char* file : {"calibration.json", "board.png", "layers.exr", "summary.json", "radiance_map/mesh.ply",
                           "radiance_map/debug_features_fev1.png", "radiance_map/debug_features_fev2.png",
                           "radiance_map/debug_mesh_fev1.png", "radiance_map/debug_calibration.png"}) {
    EXPECT_TRUE(fs::is_regular_file(state / file)) << state / file;
  }

  // The saved layers composite the recording's first viewport frame close to the truth:
  // the objects lit by the scene's true light, from its true camera, at its true scale.
  const ConfigLoad loaded = load_config_file(config_file);
  ASSERT_TRUE(loaded.ok()) << loaded.report();
  const Result<Layers> layers = load_layers(state / "layers.exr");
  ASSERT_TRUE(layers.ok()) << layers.error().message;
  const Result<Recording> recording = Recording::open(work_ / "recording");
  ASSERT_TRUE(recording.ok()) << recording.error().message;
  const RecordedCamera& viewport_camera = recording->manifest().cameras.front();
  const auto viewport_frames = recording->manifest().frames_of(viewport_camera.name, FrameRole::kViewport);
  ASSERT_FALSE(viewport_frames.empty());
  const RecordedFrame& first = recording->manifest().frames[viewport_frames.front()];
  const Result<cv::Mat> native = recording->load_image(first);
  ASSERT_TRUE(native.ok()) << native.error().message;
  const cv::Mat frame = to_bgr8(*native, first.pixel_format).value();
  SceneLoad scene = load_scene_file(work_ / "recording" / "truth" / "scene.toml");
  ASSERT_TRUE(scene.ok()) << scene.report();
  cv::Rect region = layers->bounds;
  region.x -= kTruthMarginPx;
  region.y -= kTruthMarginPx;
  region.width += 2 * kTruthMarginPx;
  region.height += 2 * kTruthMarginPx;
  TruthOptions truth_options;
  truth_options.reflected_frequency = kTruthReflectedFrequency;
  truth_options.viewport_exposure_us = first.exposure_us;  // the lab's viewport is auto-exposed
  const TruthRender truth = render_truth_layers(SimScene(*scene.scene), sim_viewport_camera(scene.scene->viewport),
                                                build_objects(loaded.config->objects, work_), loaded.config->render,
                                                truth_options, region);
  const ResponseLut response = ResponseLut::srgb();
  cv::Mat tested_composite, truth_composite;
  Compositor(*layers, response).composite(frame, tested_composite);
  Compositor(truth.layers, response).composite(frame, truth_composite);
  const CompositeMetrics m = compare_composites(truth.layers, truth_composite, *layers, tested_composite);
  EXPECT_GT(m.psnr_object_db, kMinObjectPsnrDb) << m.object_pixels << " object pixels";
  EXPECT_GT(m.psnr_shadow_db, kMinShadowPsnrDb) << m.shadow_pixels << " shadow pixels";
  EXPECT_LT(m.shadow_ratio_mae, kMaxShadowRatioMae) << m.ratio_pixels << " pixels";
  std::printf("against the truth: psnr_object_db %.2f (%zu px), psnr_shadow_db %.2f (%zu px), shadow_ratio_mae %.4f\n",
              m.psnr_object_db, m.object_pixels, m.psnr_shadow_db, m.shadow_pixels, m.shadow_ratio_mae);

  // A restart composites from the saved state at once: the bounded run ends without
  // waiting for its own start-up build.
  Process again({OMNILUX_BINARY, "run", "--config", config_file.string(), "--frames", "5"}, work_ / "rerun.log");
  const std::optional<int> again_exit = again.wait_exit(kRunTimeout);
  ASSERT_TRUE(again_exit) << read_all(work_ / "rerun.log");
  EXPECT_EQ(*again_exit, 0) << read_all(work_ / "rerun.log");
  const nlohmann::json rerun = nlohmann::json::parse(read_all(work_ / "state" / "report.json"));
  EXPECT_EQ(rerun["map"]["origin"], "loaded") << rerun["map"].dump(2);

  // SIGTERM while the start-up build renders the layers (seconds of work): the daemon
  // stops within its 2 s budget, the build cancelled, and exits 0.
  Process rendering({OMNILUX_BINARY, "run", "--config", config_file.string()}, work_ / "sigterm.log");
  ASSERT_TRUE(rendering.ok());
  httplib::Client client("127.0.0.1", port);
  client.set_connection_timeout(1s);
  const bool in_render = testing::eventually(
      [&] {
        const auto r = client.Get("/status");
        if (!r || r->status != 200) return false;
        const nlohmann::json status = nlohmann::json::parse(r->body);
        return status["rebuild"]["phase"] == "render";
      },
      kRenderReached);
  ASSERT_TRUE(in_render) << read_all(work_ / "sigterm.log");
  rendering.signal(SIGTERM);
  const std::optional<int> stopped = rendering.wait_exit(kStopBudget);
  const std::string stop_log = read_all(work_ / "sigterm.log");
  ASSERT_TRUE(stopped) << "still running " << kStopBudget.count() << " ms after SIGTERM\n" << stop_log;
  EXPECT_EQ(*stopped, 0) << stop_log;
  EXPECT_NE(stop_log.find("map build cancelled by shutdown"), std::string::npos) << stop_log;
  EXPECT_EQ(stop_log.find("leaving it behind"), std::string::npos) << stop_log;
}

}  // namespace
}  // namespace omnilux
