#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>

#include "drivers/camera_registry.h"
#include "drivers/replay_camera.h"
#include "tests/drivers/recording_fixture.h"

namespace omnilux {
namespace {

using namespace std::chrono_literals;
using omnilux::testing::TempDir;
using ::testing::HasSubstr;

// Generous: a loaded 2-core CI machine; only reached when something is broken.
constexpr auto kFrameTimeout = 2000ms;
// Seeds of the fixture's pattern images, in the order write_recording() adds frames.
constexpr int kFirstViewportSeed = 0;
constexpr int kFirstC1Seed = 4;
constexpr int kFirstC2Seed = 7;

bool shows(const Frame& f, int seed) {
  const cv::Mat expected = testing::pattern_image(f.pixel_format, f.width, f.height, seed);
  return f.image.size() == expected.size() && cv::norm(f.image, expected, cv::NORM_INF) == 0;
}

class ReplayCameraTest : public ::testing::Test {
 protected:
  void SetUp() override { testing::write_recording(dir_.path()); }

  CameraOptions viewport() const {
    CameraOptions o;
    o.name = "viewport";
    o.role = CameraRole::kViewport;
    o.driver = DriverKind::kReplay;
    o.device = dir_.path().string();
    o.replay.paced = false;
    return o;
  }
  CameraOptions fisheye() const {
    CameraOptions o = viewport();
    o.name = "fisheye";
    o.role = CameraRole::kFisheye;
    o.exposures_us = {250, 1000, 4000};
    o.positions = testing::rig_positions();
    return o;
  }
  std::unique_ptr<Camera> open(const CameraOptions& o) {
    Result<std::unique_ptr<Camera>> camera = make_camera(o);
    EXPECT_TRUE(camera.ok()) << camera.error().message;
    if (!camera.ok()) return nullptr;
    Status s = (*camera)->open_and_configure();
    EXPECT_TRUE(s.ok()) << s.error().message;
    return std::move(*camera);
  }

  TempDir dir_{"replay"};
};

TEST_F(ReplayCameraTest, BracketsComeInOrderWithTheRecordedExposureTags) {
  auto camera = open(fisheye());
  ASSERT_TRUE(camera);
  EXPECT_TRUE(camera->capabilities().selects_position);
  for (const auto& [tag, seed] : {std::pair{"C1", kFirstC1Seed}, {"C2", kFirstC2Seed}}) {
    SCOPED_TRACE(tag);
    ASSERT_TRUE(camera->select_position(tag).ok());
    Result<std::vector<Frame>> bracket = camera->capture_bracket({250, 1000, 4000});
    ASSERT_TRUE(bracket.ok()) << bracket.error().message;
    ASSERT_EQ(bracket->size(), 3u);
    const double exposures[] = {250, 1000, 4000};
    for (int i = 0; i < 3; ++i) {
      const Frame& f = (*bracket)[i];
      EXPECT_EQ(f.requested_exposure_us, exposures[i]);
      EXPECT_EQ(f.exposure_us, exposures[i]);
      EXPECT_EQ(f.camera, "fisheye");
      EXPECT_EQ(f.pixel_format, PixelFormat::kMono16);
      EXPECT_TRUE(shows(f, seed + i)) << "frame " << i << " is not the recorded one";
    }
  }
  // A sub-bracket picks the frames it asks for.
  Result<std::vector<Frame>> two = camera->capture_bracket({1000, 4000});
  ASSERT_TRUE(two.ok());
  EXPECT_TRUE(shows((*two)[0], kFirstC2Seed + 1));
}

TEST_F(ReplayCameraTest, AnExposureNotInTheRecordingIsAClearError) {
  auto camera = open(fisheye());
  ASSERT_TRUE(camera);
  ASSERT_TRUE(camera->select_position("C1").ok());
  Result<std::vector<Frame>> bracket = camera->capture_bracket({250, 2000});
  ASSERT_FALSE(bracket.ok());
  EXPECT_EQ(bracket.error().code, ErrorCode::kUnsupported);
  EXPECT_EQ(bracket.error().message,
            "camera 'fisheye' (replay " + dir_.path().string() +
                "): exposure 2000 us is not in the recording at C1 (recorded: 250, 1000, 4000 us)");
}

TEST_F(ReplayCameraTest, NegotiationAdjustsToTheRecording) {
  Result<std::unique_ptr<Camera>> camera = make_camera(fisheye());
  ASSERT_TRUE(camera.ok());
  ASSERT_TRUE((*camera)->open().ok());
  StreamConfig asked = StreamConfig::from_options(fisheye());
  asked.exposure_us = 900;
  const ConfigCheck check = (*camera)->validate(asked);
  EXPECT_EQ(check.status, ConfigStatus::kAdjusted);
  EXPECT_EQ(check.config.pixel_format, PixelFormat::kMono16);
  EXPECT_EQ(check.config.width, 16);
  EXPECT_EQ(check.config.exposure_us, 1000);  // the nearest recorded exposure
  EXPECT_EQ(check.message, "pixel_format rgb8 -> mono16, width 0 -> 16, height 0 -> 12, exposure_us 900 -> 1000");
}

TEST_F(ReplayCameraTest, ViewportFramesAsFastAsAskedThenTheEnd) {
  auto camera = open(viewport());
  ASSERT_TRUE(camera);
  ASSERT_TRUE(camera->start().ok());
  for (int i = 0; i < 3; ++i) {
    Result<Frame> f = camera->next_frame(kFrameTimeout);
    ASSERT_TRUE(f.ok()) << f.error().message;
    EXPECT_EQ(f->sequence, static_cast<std::uint64_t>(i));
    EXPECT_TRUE(shows(*f, kFirstViewportSeed + i));
  }
  Result<Frame> end = camera->next_frame(kFrameTimeout);
  ASSERT_FALSE(end.ok());
  EXPECT_EQ(end.error().code, ErrorCode::kDisconnected);
  EXPECT_THAT(end.error().message, HasSubstr("the recording ended after 3 frames"));
  EXPECT_EQ(camera->stats().dropped, 0u);  // as fast as asked: nothing is dropped
}

TEST_F(ReplayCameraTest, ViewportLoops) {
  CameraOptions o = viewport();
  o.replay.loop = true;
  auto camera = open(o);
  ASSERT_TRUE(camera);
  ASSERT_TRUE(camera->start().ok());
  for (int i = 0; i < 7; ++i) {
    Result<Frame> f = camera->next_frame(kFrameTimeout);
    ASSERT_TRUE(f.ok()) << f.error().message;
    EXPECT_TRUE(shows(*f, kFirstViewportSeed + i % 3)) << "frame " << i;
  }
}

TEST_F(ReplayCameraTest, PacedViewportKeepsTheRecordedRate) {
  CameraOptions o = viewport();
  o.replay.paced = true;
  o.replay.loop = true;
  auto camera = open(o);
  ASSERT_TRUE(camera);
  // Frames are due on the recorded schedule counted from start(); a frame is stamped when
  // it is served, so the first one may be stamped late (its image is loaded) while the
  // seventh is still due six periods after start: measure from start(), not frame 0.
  const std::int64_t started_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
  ASSERT_TRUE(camera->start().ok());
  // Seven frames at 30 Hz span six periods; a replay cannot be early, only late.
  constexpr auto kSixPeriods = std::chrono::nanoseconds(6 * 33'333'333);
  std::int64_t last_ns = 0;
  for (int i = 0; i < 7; ++i) {
    Result<Frame> f = camera->next_frame(kFrameTimeout);
    ASSERT_TRUE(f.ok()) << f.error().message;
    last_ns = f->timestamp_ns;
  }
  EXPECT_GE(last_ns - started_ns, kSixPeriods.count());
}

TEST_F(ReplayCameraTest, DropFaultLeavesAGap) {
  CameraOptions o = viewport();
  o.faults.drop_frame = 1;
  auto camera = open(o);
  ASSERT_TRUE(camera);
  ASSERT_TRUE(camera->start().ok());
  Result<Frame> a = camera->next_frame(kFrameTimeout);
  Result<Frame> b = camera->next_frame(kFrameTimeout);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->sequence, 0u);
  EXPECT_EQ(b->sequence, 2u);
  EXPECT_TRUE(shows(*b, kFirstViewportSeed + 2));  // the dropped frame is not shown later
  EXPECT_EQ(camera->stats().lost, 1u);
}

TEST_F(ReplayCameraTest, CorruptFaultIsAnInvalidFrameAndTheStreamGoesOn) {
  CameraOptions o = viewport();
  o.faults.corrupt_frame = 1;
  auto camera = open(o);
  ASSERT_TRUE(camera);
  ASSERT_TRUE(camera->start().ok());
  ASSERT_TRUE(camera->next_frame(kFrameTimeout).ok());
  Result<Frame> bad = camera->next_frame(kFrameTimeout);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidFrame);
  EXPECT_THAT(bad.error().message, HasSubstr("frame 1 is 16x12 rgb8 (16x11 pixels), configured 16x12 rgb8"));
  Result<Frame> next = camera->next_frame(kFrameTimeout);
  ASSERT_TRUE(next.ok()) << next.error().message;
  EXPECT_EQ(next->sequence, 2u);
}

TEST_F(ReplayCameraTest, DisconnectFaultLastsUntilReopened) {
  CameraOptions o = viewport();
  o.replay.loop = true;
  o.faults.disconnect_frame = 2;
  auto camera = open(o);
  ASSERT_TRUE(camera);
  ASSERT_TRUE(camera->start().ok());
  ASSERT_TRUE(camera->next_frame(kFrameTimeout).ok());
  ASSERT_TRUE(camera->next_frame(kFrameTimeout).ok());
  Result<Frame> gone = camera->next_frame(kFrameTimeout);
  ASSERT_FALSE(gone.ok());
  EXPECT_EQ(gone.error().code, ErrorCode::kDisconnected);
  EXPECT_THAT(gone.error().message, HasSubstr("disconnected at frame 2 (injected fault)"));
  camera->stop();
  Status restart = camera->start();
  ASSERT_FALSE(restart.ok());
  EXPECT_EQ(restart.error().code, ErrorCode::kDisconnected);
  camera->close();
  ASSERT_TRUE(camera->open_and_configure().ok());
  ASSERT_TRUE(camera->start().ok());
  EXPECT_TRUE(camera->next_frame(kFrameTimeout).ok());
}

TEST_F(ReplayCameraTest, DelayFaultHoldsOneFrameBack) {
  CameraOptions o = viewport();
  o.faults.delay_frame = 1;
  o.faults.delay_ms = 300;
  auto camera = open(o);
  ASSERT_TRUE(camera);
  ASSERT_TRUE(camera->start().ok());
  ASSERT_TRUE(camera->next_frame(kFrameTimeout).ok());
  // Far below the injected 300 ms, far above the time an unpaced replay needs.
  Result<Frame> late = camera->next_frame(50ms);
  ASSERT_FALSE(late.ok());
  EXPECT_EQ(late.error().code, ErrorCode::kTimeout);
  Result<Frame> arrived = camera->next_frame(kFrameTimeout);
  ASSERT_TRUE(arrived.ok()) << arrived.error().message;
  EXPECT_EQ(arrived->sequence, 1u);
}

TEST_F(ReplayCameraTest, ExposureLagFramesAreDiscardedFromBrackets) {
  CameraOptions o = fisheye();
  o.faults.exposure_lag_frames = 3;
  auto camera = open(o);
  ASSERT_TRUE(camera);
  ASSERT_TRUE(camera->select_position("C1").ok());
  Result<std::vector<Frame>> bracket = camera->capture_bracket({250, 1000, 4000});
  ASSERT_TRUE(bracket.ok()) << bracket.error().message;
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(shows((*bracket)[i], kFirstC1Seed + i)) << "frame " << i;
  // Two exposure changes (the first exposure is the configured one), three stale frames each.
  EXPECT_GE(camera->stats().discarded, 2u * 3u);
}

TEST_F(ReplayCameraTest, ExposureLagBeyondTheSettleLimitFailsTheBracket) {
  CameraOptions o = fisheye();
  o.faults.exposure_lag_frames = 20;
  auto camera = open(o);
  ASSERT_TRUE(camera);
  ASSERT_TRUE(camera->select_position("C1").ok());
  Result<std::vector<Frame>> bracket = camera->capture_bracket({250, 1000});
  ASSERT_FALSE(bracket.ok());
  EXPECT_EQ(bracket.error().code, ErrorCode::kInvalidFrame);
  EXPECT_THAT(bracket.error().message, HasSubstr("exposure 1000 us (requested 1000 us) not applied after 9 frames"));
}

TEST_F(ReplayCameraTest, WrongCameraOrRoleOrFolderIsNamed) {
  CameraOptions o = viewport();
  o.name = "nosuch";
  Result<std::unique_ptr<Camera>> camera = make_camera(o);
  ASSERT_TRUE(camera.ok());
  Status s = (*camera)->open();
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.error().message, HasSubstr("the recording has no camera 'nosuch' (recorded: viewport, fisheye)"));

  CameraOptions role = fisheye();
  role.name = "viewport";
  s = (*make_camera(role))->open();
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.error().message, HasSubstr("the recorded camera 'viewport' is a viewport camera, the config says fisheye"));

  CameraOptions folder = viewport();
  folder.device = (dir_.path() / "nothing").string();
  s = (*make_camera(folder))->open();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kNotFound);
  EXPECT_THAT(s.error().message, HasSubstr("no recording folder there"));
}


// A recording whose light changes once: its second state repeats the three viewport
// frames and the brackets (seeds as write_recording() adds them).
class ReplayTimelineTest : public ReplayCameraTest {
 protected:
  void SetUp() override {}
  void write(testing::RecordingSpec spec) {
    spec.later_states = 1;
    testing::write_recording(dir_.path(), spec);
  }
  // State 1 from t = 10 s; a viewport whose replay starts there.
  CameraOptions viewport_from_10_s() {
    testing::RecordingSpec spec;
    spec.timed_by_frame = false;
    write(spec);
    CameraOptions o = viewport();
    o.replay.start_s = 10;
    return o;
  }
  // State 1's frames follow state 0's ten (3 viewport, 1 calibration, 2 × 3 bracket).
  static constexpr int kFirstLaterViewportSeed = 10;
  static constexpr int kFirstLaterC1Seed = 13;
};

TEST_F(ReplayTimelineTest, AtFrameSwitchesTheViewportAndTheFisheyeTogether) {
  write({});  // state 1 from viewport frame 2
  auto viewport_camera = open(viewport());
  auto fisheye_camera = open(fisheye());
  ASSERT_TRUE(viewport_camera && fisheye_camera);
  EXPECT_EQ(replay_state(dir_.path()), 0);
  EXPECT_FALSE(replay_state_since(dir_.path(), 1));
  ASSERT_TRUE(fisheye_camera->select_position("C1").ok());
  Result<std::vector<Frame>> before = fisheye_camera->capture_bracket({1000});
  ASSERT_TRUE(before.ok()) << before.error().message;
  EXPECT_TRUE(shows(before->front(), kFirstC1Seed + 1));

  ASSERT_TRUE(viewport_camera->start().ok());
  // Frames 0 and 1 are the first light's, frame 2 the second's (its third frame).
  for (int i = 0; i < 3; ++i) {
    Result<Frame> f = viewport_camera->next_frame(kFrameTimeout);
    ASSERT_TRUE(f.ok()) << f.error().message;
    EXPECT_TRUE(shows(*f, i < 2 ? kFirstViewportSeed + i : kFirstLaterViewportSeed + i)) << "frame " << i;
  }
  EXPECT_EQ(replay_state(dir_.path()), 1);
  const auto since = replay_state_since(dir_.path(), 1);
  ASSERT_TRUE(since);
  EXPECT_LE(*since, std::chrono::steady_clock::now());
  // The fisheye, another camera on the same recording, serves the second light now.
  Result<std::vector<Frame>> after = fisheye_camera->capture_bracket({250, 1000, 4000});
  ASSERT_TRUE(after.ok()) << after.error().message;
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(shows((*after)[k], kFirstLaterC1Seed + k)) << k;
}

TEST_F(ReplayTimelineTest, StartSPutsTheReplayWhereItsTimelineSays) {
  auto camera = open(viewport_from_10_s());
  ASSERT_TRUE(camera);
  EXPECT_EQ(replay_state(dir_.path()), 1);
  ASSERT_TRUE(camera->start().ok());
  Result<Frame> f = camera->next_frame(kFrameTimeout);
  ASSERT_TRUE(f.ok()) << f.error().message;
  EXPECT_TRUE(shows(*f, kFirstLaterViewportSeed));
  // In force from the start of the replay: the switch time is its start.
  const auto since = replay_state_since(dir_.path(), 1);
  ASSERT_TRUE(since);
  EXPECT_EQ(*since, replay_state_since(dir_.path(), 0));
}

TEST_F(ReplayTimelineTest, TheTimelineClockEndsWithTheLastCameraOfTheRecording) {
  const CameraOptions o = viewport_from_10_s();
  {
    auto camera = open(o);
    ASSERT_TRUE(camera);
    EXPECT_EQ(replay_state(dir_.path()), 1);
  }
  EXPECT_FALSE(replay_state(dir_.path()));
  // A new replay starts its own clock, here at the start of the timeline.
  auto camera = open(viewport());
  ASSERT_TRUE(camera);
  EXPECT_EQ(replay_state(dir_.path()), 0);
}

TEST_F(ReplayTimelineTest, ALaterStateMetersAtTheEarlierBracketsExposures) {
  testing::RecordingSpec spec;
  spec.later_exposures_us = {500, 1000, 8000};  // metering frames at 250 and 4000 us
  write(spec);
  CameraOptions o = viewport();
  auto viewport_camera = open(o);
  auto fisheye_camera = open(fisheye());
  ASSERT_TRUE(viewport_camera && fisheye_camera);
  ASSERT_TRUE(fisheye_camera->select_position("C1").ok());
  EXPECT_EQ(fisheye_camera->recorded_bracket("C1"), (std::vector<double>{250, 1000, 4000}));
  ASSERT_TRUE(viewport_camera->start().ok());
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(viewport_camera->next_frame(kFrameTimeout).ok());
  ASSERT_EQ(replay_state(dir_.path()), 1);
  // The daemon takes the recorded bracket of the light now, and meters where it did.
  EXPECT_EQ(fisheye_camera->recorded_bracket("C1"), (std::vector<double>{500, 1000, 8000}));
  Result<std::vector<Frame>> metering = fisheye_camera->capture_bracket({4000});
  ASSERT_TRUE(metering.ok()) << metering.error().message;
  EXPECT_TRUE(shows(metering->front(), kFirstLaterC1Seed + 1));  // C1's metering frames: 250, 4000 us
  Result<std::vector<Frame>> bracket = fisheye_camera->capture_bracket({500, 1000, 8000});
  ASSERT_TRUE(bracket.ok()) << bracket.error().message;
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(shows((*bracket)[k], kFirstLaterC1Seed + 2 + k)) << k;
}

}  // namespace
}  // namespace omnilux
