// How the rig takes a fisheye bracket: a replay takes what was recorded, a configured
// bracket is taken as listed, and otherwise the bracket is planned from metering frames,
// within the camera's exposure range (or the config's narrower one), the same bracket a
// simulated recording of that scene holds.
#include "runtime/bracket_capture.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <numbers>

#include "drivers/camera_registry.h"
#include "pipeline/map/map_options.h"
#include "sim/sim_bracket.h"
#include "sim/sim_camera.h"
#include "sim/sim_recording.h"
#include "tests/sim/tiny_lab.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

// A first frame renders the scene; a loaded machine adds seconds.
const BracketOptions kPatient{std::chrono::milliseconds(20000), 8, {}};
// The daemon meters from its own frames (their own noise) where the simulated
// recording meters from its: the plans agree to a fraction of a stop at either end.
constexpr double kPlanAgreementStops = 0.5;

CameraOptions sim_fisheye() {
  CameraOptions c;
  c.name = "fisheye";
  c.role = CameraRole::kFisheye;
  c.driver = DriverKind::kSim;
  c.frame_rate_hz = 200;
  c.positions = SceneOptions{}.fisheye.positions;
  return c;
}

std::unique_ptr<Camera> open_sim(const CameraOptions& options, const SceneOptions& scene) {
  Result<std::unique_ptr<Camera>> made = make_sim_camera(options, scene, "tiny lab");
  EXPECT_TRUE(made) << made.error().message;
  if (!made) return nullptr;
  EXPECT_TRUE((*made)->open_and_configure());
  return std::move(made).value();
}

BracketPlanning lens_planning(const SimRig& rig) {
  BracketPlanning planning;
  planning.roi = rig.fisheye_camera("C1").field_mask(MapOptions{}.theta_max_deg * std::numbers::pi / 180.0);
  return planning;
}

TEST(BracketCapture, PlannedOnALiveCameraAsTheSimulatedRecordingPlansIt) {
  const SceneOptions scene = testing::tiny_lab();
  ASSERT_TRUE(scene.fisheye.exposures_us.empty());
  const SimRig rig(scene);
  std::unique_ptr<Camera> camera = open_sim(sim_fisheye(), scene);
  ASSERT_TRUE(camera);
  Result<TakenBracket> taken = take_bracket(*camera, "C1", lens_planning(rig), kPatient);
  ASSERT_TRUE(taken) << taken.error().message;
  EXPECT_EQ(taken->source, "planned");
  ASSERT_TRUE(taken->plan);
  EXPECT_GE(taken->plan->metered_us.size(), 1u);
  ASSERT_FALSE(taken->frames.empty());
  ASSERT_EQ(taken->frames.size(), taken->plan->plan.exposures_us.size());
  for (std::size_t k = 0; k < taken->frames.size(); ++k) {
    EXPECT_EQ(taken->frames[k].exposure_us, taken->plan->plan.exposures_us[k]);
    EXPECT_GE(taken->frames[k].exposure_us, scene.fisheye.min_exposure_us);
    EXPECT_LE(taken->frames[k].exposure_us, scene.fisheye.max_exposure_us);
  }
  const SimBracket recorded = sim_fisheye_bracket(rig, "C1");
  ASSERT_TRUE(recorded.planned);
  EXPECT_LE(std::abs(std::log2(taken->frames.front().exposure_us / recorded.exposures_us.front())), kPlanAgreementStops);
  EXPECT_LE(std::abs(std::log2(taken->frames.back().exposure_us / recorded.exposures_us.back())), kPlanAgreementStops);
  EXPECT_NE(describe_bracket(*taken, "C1").find("planned from"), std::string::npos);
}

TEST(BracketCapture, TheConfigsRangeNarrowsTheCamerasAndAListIsTakenAsItIs) {
  const SceneOptions scene = testing::tiny_lab();
  const SimRig rig(scene);
  CameraOptions narrow = sim_fisheye();
  narrow.min_exposure_us = 2000;  // longer than the lab's planned shortest
  std::unique_ptr<Camera> camera = open_sim(narrow, scene);
  ASSERT_TRUE(camera);
  Result<TakenBracket> taken = take_bracket(*camera, "C2", lens_planning(rig), kPatient);
  ASSERT_TRUE(taken) << taken.error().message;
  EXPECT_EQ(taken->frames.front().exposure_us, narrow.min_exposure_us);
  EXPECT_TRUE(taken->plan->plan.short_end_limited);

  CameraOptions listed = sim_fisheye();
  listed.exposures_us = {500, 2000};
  camera = open_sim(listed, scene);
  ASSERT_TRUE(camera);
  taken = take_bracket(*camera, "C1", lens_planning(rig), kPatient);
  ASSERT_TRUE(taken) << taken.error().message;
  EXPECT_EQ(taken->source, "configured");
  EXPECT_FALSE(taken->plan);
  ASSERT_EQ(taken->frames.size(), 2u);
  EXPECT_EQ(taken->frames[1].exposure_us, 2000);
}

TEST(BracketCapture, PastTheCamerasLongestExposureTheGainIsRaisedAndSetBack) {
  SceneOptions scene = testing::tiny_lab();
  const SimBracket free = sim_fisheye_bracket(SimRig(scene), "C1");
  ASSERT_TRUE(free.planned);
  ASSERT_EQ(free.gain, 1);
  // A camera that cannot expose as long as the room's dark end needs: a quarter of it.
  constexpr double kShortfall = 4;
  scene.fisheye.max_exposure_us = free.exposures_us.back() / kShortfall;
  ASSERT_GT(free.exposures_us.front() / kShortfall, scene.fisheye.min_exposure_us);
  const SimRig rig(scene);
  const SimBracket recorded = sim_fisheye_bracket(rig, "C1");
  EXPECT_LE(std::abs(std::log2(recorded.gain / kShortfall)), kPlanAgreementStops);

  std::unique_ptr<Camera> camera = open_sim(sim_fisheye(), scene);
  ASSERT_TRUE(camera);
  Result<TakenBracket> taken = take_bracket(*camera, "C1", lens_planning(rig), kPatient);
  ASSERT_TRUE(taken) << taken.error().message;
  ASSERT_TRUE(taken->plan);
  const double gain = taken->plan->plan.gain;
  EXPECT_LE(std::abs(std::log2(gain / kShortfall)), kPlanAgreementStops);
  for (const Frame& f : taken->frames) {
    EXPECT_LE(f.exposure_us, scene.fisheye.max_exposure_us);
    EXPECT_DOUBLE_EQ(f.gain, gain);  // the configured gain is 1
  }
  EXPECT_EQ(camera->configuration().gain, 1);  // set back for the stream
  EXPECT_NE(describe_bracket(*taken, "C1").find("gain raised"), std::string::npos) << describe_bracket(*taken, "C1");

  // The config holds the gain where it is.
  CameraOptions fixed = sim_fisheye();
  fixed.max_gain = 1;
  camera = open_sim(fixed, scene);
  ASSERT_TRUE(camera);
  taken = take_bracket(*camera, "C1", lens_planning(rig), kPatient);
  ASSERT_TRUE(taken) << taken.error().message;
  EXPECT_EQ(taken->plan->plan.gain, 1);
  EXPECT_TRUE(taken->plan->plan.long_end_limited);
  for (const Frame& f : taken->frames) EXPECT_EQ(f.gain, 1);
}

TEST(BracketCapture, AReplayTakesTheRecordedBracket) {
  const fs::path dir = fs::temp_directory_path() / ("omnilux-bracket-capture-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const SimRig rig(testing::tiny_lab());
  ASSERT_TRUE(write_sim_recording(rig, dir, {}));
  CameraOptions replay = sim_fisheye();
  replay.driver = DriverKind::kReplay;
  replay.device = dir.string();
  replay.replay.paced = false;
  replay.exposures_us = {123, 456};  // not in the recording: a replay cannot take them
  Result<std::unique_ptr<Camera>> made = make_camera(replay);
  ASSERT_TRUE(made) << made.error().message;
  ASSERT_TRUE((*made)->open_and_configure());
  Result<TakenBracket> taken = take_bracket(**made, "C2", {}, kPatient);
  ASSERT_TRUE(taken) << taken.error().message;
  EXPECT_EQ(taken->source, "recorded");
  const std::vector<double> recorded = sim_fisheye_bracket(rig, "C2").exposures_us;
  ASSERT_EQ(taken->frames.size(), recorded.size());
  for (std::size_t k = 0; k < recorded.size(); ++k) EXPECT_EQ(taken->frames[k].exposure_us, recorded[k]);
  (*made)->close();
  fs::remove_all(dir);
}

TEST(BracketCapture, APlanThatCannotStartNamesTheCamera) {
  const SceneOptions scene = testing::tiny_lab();
  std::unique_ptr<Camera> camera = open_sim(sim_fisheye(), scene);
  ASSERT_TRUE(camera);
  BracketPlanning planning;
  planning.hdr.response = ResponseMode::kFile;
  planning.hdr.response_file = "/nonexistent/response.json";
  Result<TakenBracket> taken = take_bracket(*camera, "C1", planning, kPatient);
  ASSERT_FALSE(taken);
  EXPECT_NE(taken.error().message.find("cameras.fisheye at C1: planning the bracket"), std::string::npos)
      << taken.error().message;
  EXPECT_NE(taken.error().message.find("/nonexistent/response.json"), std::string::npos) << taken.error().message;
}

TEST(BracketCapture, LimitsComeFromTheConfigThenTheCameraThenTheDefault) {
  CameraOptions options;
  CameraCapabilities caps;
  EXPECT_EQ(bracket_limits(options, caps), ExposureLimits{});
  caps.min_exposure_us = 20;
  caps.max_exposure_us = 5e5;
  EXPECT_EQ(bracket_limits(options, caps).min_exposure_us, 20);
  EXPECT_EQ(bracket_limits(options, caps).max_exposure_us, 5e5);
  options.max_exposure_us = 1e5;
  EXPECT_EQ(bracket_limits(options, caps).max_exposure_us, 1e5);
  EXPECT_EQ(bracket_limits(options, caps).min_exposure_us, 20);
}

}  // namespace
}  // namespace omnilux
