// The `sim` backend through the Camera interface: brackets tagged with the exposures
// asked for, each one brighter than the last, positions that move the fisheye, the
// board in the first viewport frames, and the registry building it from a scene file.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "config/loader.h"
#include "drivers/camera_registry.h"
#include "sim/scene_loader.h"
#include "sim/sim_backend.h"
#include "sim/sim_bracket.h"
#include "sim/sim_camera.h"
#include "tests/sim/tiny_lab.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

constexpr std::chrono::milliseconds kFrameTimeout{20000};  // a first frame renders the scene

using testing::tiny_lab;

CameraOptions fisheye_options() {
  CameraOptions c;
  c.name = "fisheye";
  c.role = CameraRole::kFisheye;
  c.driver = DriverKind::kSim;
  c.exposures_us = {250, 1000, 4000};
  c.frame_rate_hz = 200;
  c.positions = SceneOptions{}.fisheye.positions;
  return c;
}

double mean_code(const cv::Mat& image) { return cv::mean(image.reshape(1))[0]; }

TEST(SimCamera, BracketFramesCarryTheirExposuresAndBrighten) {
  const SceneOptions scene = tiny_lab();
  Result<std::unique_ptr<Camera>> made = make_sim_camera(fisheye_options(), scene, "tiny lab");
  ASSERT_TRUE(made) << made.error().message;
  Camera& camera = **made;
  ASSERT_TRUE(camera.open_and_configure());
  EXPECT_EQ(camera.configuration().width, scene.fisheye.width);
  ASSERT_TRUE(camera.select_position("C1"));
  BracketOptions wait;
  wait.frame_timeout = kFrameTimeout;
  Result<std::vector<Frame>> bracket = camera.capture_bracket({250, 1000, 4000}, wait);
  ASSERT_TRUE(bracket) << bracket.error().message;
  ASSERT_EQ(bracket->size(), 3u);
  double previous = -1;
  for (std::size_t k = 0; k < 3; ++k) {
    const Frame& f = (*bracket)[k];
    EXPECT_EQ(f.exposure_us, (std::vector<double>{250, 1000, 4000})[k]);
    EXPECT_EQ(f.requested_exposure_us, f.exposure_us);
    EXPECT_EQ(f.image.cols, scene.fisheye.width);
    const double m = mean_code(f.image);
    EXPECT_GT(m, previous) << "exposure " << f.exposure_us;
    previous = m;
  }
  // The sim applies an exposure from the next frame it numbers: at most the frame being
  // rendered when an exposure was set goes, one per exposure.
  EXPECT_LE(camera.stats().discarded, 3u);

  // C2 sees the room from 0.5 m further along x: another image.
  ASSERT_TRUE(camera.select_position("C2"));
  Result<std::vector<Frame>> other = camera.capture_bracket({1000}, wait);
  ASSERT_TRUE(other) << other.error().message;
  cv::Mat diff;
  cv::absdiff((*bracket)[1].image, (*other)[0].image, diff);
  EXPECT_GT(mean_code(diff), 1.0);
  camera.close();
}

TEST(SimCamera, ViewportShowsTheBoardFirstThenTheBackground) {
  const SceneOptions scene = tiny_lab();
  CameraOptions c;
  c.name = "viewport";
  c.role = CameraRole::kViewport;
  c.driver = DriverKind::kSim;
  c.frame_rate_hz = 1;  // frames 0 and 1 fall in the board's first 2 s, frame 2 after
  Result<std::unique_ptr<Camera>> made = make_sim_camera(c, scene, "tiny lab");
  ASSERT_TRUE(made) << made.error().message;
  Camera& camera = **made;
  ASSERT_TRUE(camera.open_and_configure());
  // The lab's viewport is auto-exposed once on the board, then locked.
  ASSERT_EQ(scene.viewport.exposure_us, 0);
  const double locked_us = sim_live_exposure_us(*SimRig::shared(scene));
  EXPECT_GT(locked_us, 0);
  EXPECT_EQ(camera.configuration().exposure_us, locked_us);
  ASSERT_TRUE(camera.start());
  std::vector<Frame> frames;
  for (int i = 0; i < 3; ++i) {
    Result<Frame> f = camera.next_frame(kFrameTimeout);
    ASSERT_TRUE(f) << f.error().message;
    EXPECT_EQ(f->image.cols, scene.viewport.width);
    EXPECT_EQ(f->exposure_us, locked_us);
    frames.push_back(std::move(f).value());
  }
  camera.stop();
  camera.close();
  // Frames 0 and 1 differ by noise only; the board's white card and dots make frame 2
  // (the bare table) differ by far more.
  cv::Mat noise, board;
  cv::absdiff(frames[0].image, frames[1].image, noise);
  cv::absdiff(frames[1].image, frames[2].image, board);
  EXPECT_GT(mean_code(board), 3 * mean_code(noise) + 1.0);
}

TEST(SimCamera, ARigFormatTheSensorCannotDeliverIsRefused) {
  CameraOptions c = fisheye_options();
  c.pixel_format = PixelFormat::kMono16;  // the lab's fisheye sensor has 8 bits
  Result<std::unique_ptr<Camera>> made = make_sim_camera(c, tiny_lab(), "tiny lab");
  ASSERT_TRUE(made) << made.error().message;
  ASSERT_TRUE((*made)->open());
  const ConfigCheck check = (*made)->validate(StreamConfig::from_options(c));
  EXPECT_EQ(check.status, ConfigStatus::kInvalid);
  EXPECT_NE(check.message.find("8-bit sensor"), std::string::npos) << check.message;
  (*made)->close();
}

TEST(SimCamera, RegistryBuildsItFromASceneFile) {
  const fs::path file = fs::temp_directory_path() / ("omnilux_sim_camera_" + std::to_string(::getpid()) + ".toml");
  {
    std::ofstream out(file);
    out << scene_to_toml(tiny_lab());
  }
  register_sim_backend();
  CameraOptions c = fisheye_options();
  c.device = file.string();
  Result<std::unique_ptr<Camera>> made = make_camera(c);
  ASSERT_TRUE(made) << made.error().message;
  ASSERT_TRUE((*made)->open_and_configure());
  BracketOptions wait;
  wait.frame_timeout = kFrameTimeout;
  Result<std::vector<Frame>> bracket = (*made)->capture_bracket({4000}, wait);
  ASSERT_TRUE(bracket) << bracket.error().message;
  EXPECT_EQ((*bracket)[0].width, tiny_lab().fisheye.width);
  (*made)->close();

  c.device = (fs::temp_directory_path() / "omnilux_no_such_scene.toml").string();
  Result<std::unique_ptr<Camera>> missing = make_camera(c);
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
  fs::remove(file);
}

// config/examples/lab-sim.toml: both cameras build, open and negotiate on the lab.
TEST(SimCamera, TheLabSimExampleOpensBothCameras) {
  const fs::path config_file = fs::path(OMNILUX_SOURCE_DIR) / "config" / "examples" / "lab-sim.toml";
  Result<RigConfig> config = load_config(config_file);
  ASSERT_TRUE(config) << config.error().message;
  register_sim_backend();
  ASSERT_EQ(config->cameras.size(), 2u);
  for (CameraOptions c : config->cameras) {
    ASSERT_EQ(c.driver, DriverKind::kSim) << c.name;
    c.device = resolve_config_path(config_file, c.device).string();
    Result<std::unique_ptr<Camera>> made = make_camera(c);
    ASSERT_TRUE(made) << made.error().message;
    ASSERT_TRUE((*made)->open_and_configure()) << c.name;
    EXPECT_EQ((*made)->configuration().width, c.width) << c.name;
    EXPECT_EQ((*made)->configuration().height, c.height) << c.name;
    (*made)->close();
  }
}

}  // namespace
}  // namespace omnilux
