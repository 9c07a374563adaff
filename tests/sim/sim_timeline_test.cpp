// A simulated recording of a scene whose light changes: every state's frames under its
// own light, its truth scene, and a replay that plays the states in time.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>

#include <opencv2/core.hpp>

#include "drivers/camera_registry.h"
#include "drivers/recording.h"
#include "drivers/replay_camera.h"
#include "sim/scene_loader.h"
#include "sim/sim_recording.h"
#include "sim/sim_rig.h"
#include "tests/drivers/recording_fixture.h"
#include "tests/sim/tiny_lab.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

// Generous: a loaded 2-core CI machine; only reached when something is broken.
constexpr auto kFrameTimeout = 5000ms;
// Two of the six strips off take a third of the direct light from the fisheye's view:
// its codes at one exposure fall by well over this (the response compresses the rest).
constexpr double kDarkerAfterLightsOff = 0.95;

// The tiny lab whose two strips above the table go off with the second viewport frame.
SceneOptions lights_off_at_frame() {
  SceneOptions o = testing::tiny_lab();
  o.frames = 2;
  o.events = {{.at_frame = 1, .target = "lamp2", .on = false}, {.at_frame = 1, .target = "lamp5", .on = false}};
  return o;
}

class SimTimeline : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::make_unique<testing::TempDir>("sim-timeline");
    const SimRig rig(lights_off_at_frame());
    SimRecordingOptions options;
    options.scene_toml = scene_to_toml;
    Result<RecordingManifest> written = write_sim_recording(rig, dir_->path(), options);
    ASSERT_TRUE(written) << written.error().message;
  }
  static void TearDownTestSuite() { dir_.reset(); }

  static Recording open() {
    Result<Recording> rec = Recording::open(dir_->path());
    EXPECT_TRUE(rec) << rec.error().message;
    return std::move(rec).value();
  }
  static CameraOptions replay(const std::string& name, CameraRole role) {
    CameraOptions o;
    o.name = name;
    o.role = role;
    o.driver = DriverKind::kReplay;
    o.device = dir_->path().string();
    o.replay.paced = false;
    if (role == CameraRole::kFisheye) o.positions = SceneOptions{}.fisheye.positions;
    return o;
  }

  static std::unique_ptr<testing::TempDir> dir_;
};
std::unique_ptr<testing::TempDir> SimTimeline::dir_;

double mean(const cv::Mat& image) {
  const cv::Scalar m = cv::mean(image);
  return (m[0] + m[1] + m[2]) / 3;
}

TEST_F(SimTimeline, TheManifestsTimelineHasBothStatesAndTheirTruth) {
  const Recording rec = open();
  const RecordingManifest& m = rec.manifest();
  const std::vector<RecordedState> timeline = recorded_timeline(m);
  ASSERT_EQ(timeline.size(), 2u);
  EXPECT_EQ(timeline[1].at_frame, 1);
  EXPECT_FALSE(timeline[1].at_s);
  // State 0 is the recording of the lab as it always was; state 1 repeats the live frames.
  EXPECT_EQ(m.frames_of("viewport", FrameRole::kCalibration).size(), 1u);
  EXPECT_EQ(m.frames_of("viewport", FrameRole::kViewport).size(), 2u);
  EXPECT_EQ(m.frames_of("viewport", FrameRole::kViewport, "", 1).size(), 2u);
  EXPECT_TRUE(m.frames_of("viewport", FrameRole::kCalibration, "", 1).empty());
  std::set<std::string> truth;
  for (const TruthFile& t : m.truth) truth.insert(t.file);
  for (const char* file : {"truth/truth.json", "truth/states/0/scene.toml", "truth/states/1/scene.toml",
                           "truth/states/1/truth.json", "truth/states/1/viewport_background.exr",
                           "truth/states/1/fisheye_C1.exr", "truth/states/1/table_irradiance.exr"}) {
    EXPECT_TRUE(truth.count(file)) << file;
  }
  EXPECT_FALSE(truth.count("truth/states/1/viewport_calibration.exr"));  // the calibration is state 0's

  // The state's truth is a static scene with the strips off, as composite --truth-scene takes it.
  Result<SceneOptions> later = load_scene(rec.path_of(timeline[1].scene));
  ASSERT_TRUE(later) << later.error().message;
  EXPECT_TRUE(later->events.empty());
  const SceneState expected = scene_states(lights_off_at_frame())[1];
  EXPECT_EQ(*later, expected.scene);
  for (const LampOptions& l : later->lamps) {
    if (l.name == "lamp2" || l.name == "lamp5") {
      EXPECT_EQ(l.radiance, (Rgb{0, 0, 0})) << l.name;
    }
  }
  Result<SceneOptions> first = load_scene(rec.path_of(timeline[0].scene));
  ASSERT_TRUE(first) << first.error().message;
  EXPECT_EQ(*first, scene_states(lights_off_at_frame())[0].scene);
}

TEST_F(SimTimeline, EachBracketIsTakenUnderItsStatesLight) {
  const Recording rec = open();
  const RecordingManifest& m = rec.manifest();
  for (const char* tag : {"C1", "C2"}) {
    SCOPED_TRACE(tag);
    const std::vector<std::size_t> before = m.frames_of("fisheye", FrameRole::kBracket, tag);
    std::vector<std::size_t> after = m.frames_of("fisheye", FrameRole::kBracket, tag, 1);
    ASSERT_FALSE(before.empty());
    ASSERT_FALSE(after.empty());
    const std::vector<std::size_t> metering = m.frames_of("fisheye", FrameRole::kMetering, tag, 1);
    after.insert(after.end(), metering.begin(), metering.end());
    // Every exposure of the first bracket is there in the second state (in its bracket
    // or as a metering frame), and darker.
    int compared = 0;
    for (std::size_t i : before) {
      const RecordedFrame& f0 = m.frames[i];
      const auto same = std::find_if(after.begin(), after.end(),
                                     [&](std::size_t j) { return m.frames[j].exposure_us == f0.exposure_us; });
      ASSERT_NE(same, after.end()) << f0.exposure_us << " us";
      const RecordedFrame& f1 = m.frames[*same];
      const cv::Mat a = rec.load_image(f0).value(), b = rec.load_image(f1).value();
      const double m0 = mean(a), m1 = mean(b);
      if (m0 < 5 || m0 > 250) continue;  // black or clipped: nothing to compare
      EXPECT_LT(m1, kDarkerAfterLightsOff * m0) << f0.exposure_us << " us";
      ++compared;
    }
    EXPECT_GT(compared, 0);
  }
}

TEST_F(SimTimeline, TheReplayCamerasSwitchTogetherAtTheFrame) {
  const Recording rec = open();
  const RecordingManifest& m = rec.manifest();
  auto viewport = make_camera(replay("viewport", CameraRole::kViewport)).value();
  auto fisheye = make_camera(replay("fisheye", CameraRole::kFisheye)).value();
  ASSERT_TRUE(viewport->open_and_configure().ok());
  ASSERT_TRUE(fisheye->open_and_configure().ok());
  ASSERT_TRUE(fisheye->select_position("C1").ok());
  const auto exposures = [&](int state) {
    std::vector<double> out;
    for (std::size_t i : m.frames_of("fisheye", FrameRole::kBracket, "C1", state)) out.push_back(m.frames[i].exposure_us);
    return out;
  };
  EXPECT_EQ(fisheye->recorded_bracket("C1"), exposures(0));
  EXPECT_EQ(replay_state(dir_->path()), 0);

  ASSERT_TRUE(viewport->start().ok());
  const std::vector<std::size_t> first = m.frames_of("viewport", FrameRole::kViewport);
  const std::vector<std::size_t> later = m.frames_of("viewport", FrameRole::kViewport, "", 1);
  for (int i = 0; i < 2; ++i) {
    Result<Frame> f = viewport->next_frame(kFrameTimeout);
    ASSERT_TRUE(f.ok()) << f.error().message;
    const cv::Mat expected = rec.load_image(m.frames[i == 0 ? first[0] : later[1]]).value();
    EXPECT_EQ(cv::norm(f->image, expected, cv::NORM_INF), 0) << "frame " << i;
  }
  EXPECT_EQ(replay_state(dir_->path()), 1);
  EXPECT_TRUE(replay_state_since(dir_->path(), 1));
  // The fisheye serves the second light: its bracket, frame for frame.
  const std::vector<double> bracket = exposures(1);
  EXPECT_EQ(fisheye->recorded_bracket("C1"), bracket);
  Result<std::vector<Frame>> taken = fisheye->capture_bracket(bracket);
  ASSERT_TRUE(taken.ok()) << taken.error().message;
  const std::vector<std::size_t> recorded = m.frames_of("fisheye", FrameRole::kBracket, "C1", 1);
  for (std::size_t k = 0; k < recorded.size(); ++k) {
    EXPECT_EQ(cv::norm((*taken)[k].image, rec.load_image(m.frames[recorded[k]]).value(), cv::NORM_INF), 0) << k;
  }
}

}  // namespace
}  // namespace omnilux
