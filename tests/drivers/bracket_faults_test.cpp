// Each fault a camera can have in the middle of a bracket, injected through the replay
// driver, surfaces as its own clear error naming the camera, and a bracket that met one
// is never returned in part. (The V4L2 emulator and Aravis's fake cameras have the same
// faults at their level in v4l2_camera_test.cpp and aravis_camera_test.cpp.)
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>

#include "drivers/camera_registry.h"
#include "tests/drivers/recording_fixture.h"

namespace omnilux {
namespace {

using namespace std::chrono_literals;
using ::testing::HasSubstr;
using omnilux::testing::TempDir;

const std::vector<double> kBracket = {250, 1000, 4000};

class BracketFaults : public ::testing::Test {
 protected:
  void SetUp() override { testing::write_recording(dir_.path()); }

  std::unique_ptr<Camera> fisheye(const FaultOptions& faults) {
    CameraOptions o;
    o.name = "fisheye";
    o.role = CameraRole::kFisheye;
    o.driver = DriverKind::kReplay;
    o.device = dir_.path().string();
    o.replay.paced = false;
    o.exposures_us = kBracket;
    o.positions = testing::rig_positions();
    o.faults = faults;
    Result<std::unique_ptr<Camera>> camera = make_camera(o);
    EXPECT_TRUE(camera.ok()) << camera.error().message;
    if (!camera.ok()) return nullptr;
    Status s = (*camera)->open_and_configure();
    EXPECT_TRUE(s.ok()) << s.error().message;
    EXPECT_TRUE((*camera)->select_position("C1").ok());
    return std::move(*camera);
  }

  // The bracket at C1 with `faults`; the test checks the failure.
  Result<std::vector<Frame>> bracket(const FaultOptions& faults, BracketOptions options = {}) {
    std::unique_ptr<Camera> camera = fisheye(faults);
    if (!camera) return fail(ErrorCode::kInternal, "no camera");
    Result<std::vector<Frame>> frames = camera->capture_bracket(kBracket, options);
    stats_ = camera->stats();
    return frames;
  }

  TempDir dir_{"bracket-faults"};
  CameraStats stats_;
};

TEST_F(BracketFaults, DisconnectMidBracket) {
  FaultOptions f;
  f.disconnect_frame = 1;  // the second frame of the bracket
  Result<std::vector<Frame>> frames = bracket(f);
  ASSERT_FALSE(frames.ok());
  EXPECT_EQ(frames.error().code, ErrorCode::kDisconnected);
  EXPECT_THAT(frames.error().message, HasSubstr("camera 'fisheye' (replay "));
  EXPECT_THAT(frames.error().message, HasSubstr("disconnected at frame 1"));
}

TEST_F(BracketFaults, FrameTimeout) {
  FaultOptions f;
  f.delay_frame = 2;
  f.delay_ms = 1500;
  BracketOptions options;
  // Far below the injected delay, far above what an unpaced replay needs per frame.
  options.frame_timeout = 200ms;
  Result<std::vector<Frame>> frames = bracket(f, options);
  ASSERT_FALSE(frames.ok());
  EXPECT_EQ(frames.error().code, ErrorCode::kTimeout);
  EXPECT_THAT(frames.error().message, HasSubstr("camera 'fisheye'"));
  EXPECT_THAT(frames.error().message, HasSubstr("no frame within 200 ms"));
}

TEST_F(BracketFaults, ShortBuffer) {
  FaultOptions f;
  f.corrupt_frame = 1;
  Result<std::vector<Frame>> frames = bracket(f);
  ASSERT_FALSE(frames.ok());
  EXPECT_EQ(frames.error().code, ErrorCode::kInvalidFrame);
  EXPECT_THAT(frames.error().message, HasSubstr("camera 'fisheye'"));
  EXPECT_THAT(frames.error().message, HasSubstr("frame 1 is 16x12 mono16 (16x11 pixels)"));
  EXPECT_EQ(stats_.invalid, 1u);
}

TEST_F(BracketFaults, ExposureNotApplied) {
  FaultOptions f;
  f.exposure_lag_frames = 50;  // the sensor keeps the old exposure past the settle limit
  Result<std::vector<Frame>> frames = bracket(f);
  ASSERT_FALSE(frames.ok());
  EXPECT_EQ(frames.error().code, ErrorCode::kInvalidFrame);
  EXPECT_THAT(frames.error().message, HasSubstr("exposure 1000 us (requested 1000 us) not applied after 9 frames; "
                                                "frames still report 250 us"));
}

TEST_F(BracketFaults, ALostFrameIsCountedAndTheBracketStaysWhole) {
  FaultOptions f;
  f.drop_frame = 1;  // lost in transport: the next frame at the same exposure stands in
  Result<std::vector<Frame>> frames = bracket(f);
  ASSERT_TRUE(frames.ok()) << frames.error().message;
  ASSERT_EQ(frames->size(), kBracket.size());
  for (std::size_t i = 0; i < kBracket.size(); ++i) EXPECT_EQ((*frames)[i].exposure_us, kBracket[i]);
  EXPECT_EQ(stats_.lost, 1u);
}

}  // namespace
}  // namespace omnilux
