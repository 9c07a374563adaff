#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <future>
#include <stop_token>
#include <thread>

#include "drivers/camera.h"
#include "drivers/camera_registry.h"
#include "tests/drivers/scripted_sensor.h"

namespace omnilux {
namespace {

using omnilux::testing::ScriptedCamera;
using omnilux::testing::ScriptedSensor;
using omnilux::testing::scripted_camera;
using omnilux::testing::SensorScript;
using ::testing::HasSubstr;
using namespace std::chrono_literals;

// Long enough for a loaded 2-core CI machine to produce a frame of a free-running
// scripted sensor (one every 0.2 ms); only reached when something is broken.
constexpr auto kFrameTimeout = 2000ms;
// Short waits that must run out: no frame is allowed out during them.
constexpr auto kShortTimeout = 30ms;

CameraOptions fisheye_options() {
  CameraOptions o;
  o.name = "fish";
  o.role = CameraRole::kFisheye;
  o.exposures_us = {100, 400, 1600};
  o.positions = {{"C1", {-0.25, 0.3, 0.05}, {0, 0, 0}}, {"C2", {0.25, 0.3, 0.05}, {0, 0, 0}}};
  o.pixel_format = PixelFormat::kMono8;
  return o;
}

ScriptedCamera ready_camera(SensorScript script, CameraOptions options = fisheye_options()) {
  ScriptedCamera scripted = scripted_camera(std::move(options), script);
  EXPECT_TRUE(scripted.camera->open_and_configure().ok());
  return scripted;
}

// Waits until the acquisition thread has queued `n` frames.
void wait_delivered(const Camera& camera, std::uint64_t n) {
  const auto deadline = std::chrono::steady_clock::now() + kFrameTimeout;
  while (camera.stats().delivered < n && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(1ms);
  }
}

TEST(Camera, StateMachineRefusesOperationsOutOfOrder) {
  Camera camera(fisheye_options(), std::make_unique<ScriptedSensor>(SensorScript{}));
  EXPECT_EQ(camera.state(), CameraState::kClosed);
  Status s = camera.start();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kInvalidArgument);
  EXPECT_THAT(s.error().message, HasSubstr("camera 'fish' (scripted test sensor)"));
  EXPECT_THAT(s.error().message, HasSubstr("it is closed"));
  EXPECT_FALSE(camera.next_frame(kShortTimeout).ok());

  ASSERT_TRUE(camera.open().ok());
  EXPECT_FALSE(camera.open().ok());
  EXPECT_FALSE(camera.start().ok());
  ASSERT_TRUE(camera.configure(StreamConfig::from_options(camera.options())).ok());
  EXPECT_EQ(camera.state(), CameraState::kConfigured);
  ASSERT_TRUE(camera.start().ok());
  EXPECT_EQ(camera.state(), CameraState::kStreaming);
  EXPECT_FALSE(camera.configure(camera.configuration()).ok());
  camera.stop();
  EXPECT_EQ(camera.state(), CameraState::kConfigured);
  ASSERT_TRUE(camera.start().ok());  // restartable
  camera.close();
  EXPECT_EQ(camera.state(), CameraState::kClosed);
}

TEST(Camera, NegotiationAnswersValidAdjustedOrInvalid) {
  Camera camera(fisheye_options(), std::make_unique<ScriptedSensor>(SensorScript{}));
  ASSERT_TRUE(camera.open().ok());

  StreamConfig exact;
  exact.pixel_format = PixelFormat::kMono8;
  exact.width = 32;
  exact.height = 24;
  exact.exposure_us = 1000;
  const ConfigCheck valid = camera.validate(exact);
  EXPECT_EQ(valid.status, ConfigStatus::kValid);
  EXPECT_EQ(valid.config, exact);

  StreamConfig defaults = exact;
  defaults.width = defaults.height = 0;
  defaults.exposure_us = 1004;  // the sensor's step is 10 µs
  const ConfigCheck adjusted = camera.validate(defaults);
  EXPECT_EQ(adjusted.status, ConfigStatus::kAdjusted);
  EXPECT_EQ(adjusted.config.width, 64);
  EXPECT_EQ(adjusted.config.exposure_us, 1000);
  EXPECT_EQ(adjusted.message, "width 0 -> 64, height 0 -> 48, exposure_us 1004 -> 1000");
  ASSERT_TRUE(camera.configure(defaults).ok());
  EXPECT_EQ(camera.configuration(), adjusted.config);

  StreamConfig yuyv = exact;
  yuyv.pixel_format = PixelFormat::kYuyv;
  const ConfigCheck invalid = camera.validate(yuyv);
  EXPECT_EQ(invalid.status, ConfigStatus::kInvalid);
  EXPECT_EQ(invalid.message, "no YUYV on this sensor");
  const Status refused = camera.configure(yuyv);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.error().code, ErrorCode::kUnsupported);
  EXPECT_EQ(refused.error().message,
            "camera 'fish' (scripted test sensor): cannot configure the stream: no YUYV on this sensor");

  StreamConfig half = exact;
  half.height = 0;
  EXPECT_EQ(camera.validate(half).status, ConfigStatus::kInvalid);
  StreamConfig no_gain = exact;
  no_gain.gain = 0;
  EXPECT_EQ(camera.validate(no_gain).status, ConfigStatus::kInvalid);
}

TEST(Camera, FullQueueDropsTheOldestAndCountsDrops) {
  SensorScript script;
  script.free_running = false;
  auto [camera, sensor] = ready_camera(script);
  camera->set_queue_capacity(4);
  ASSERT_TRUE(camera->start().ok());
  sensor->allow(10);
  wait_delivered(*camera, 10);
  ASSERT_EQ(camera->stats().delivered, 10u);
  for (std::uint64_t expected = 1006; expected < 1010; ++expected) {
    Result<Frame> f = camera->next_frame(kFrameTimeout);
    ASSERT_TRUE(f.ok()) << f.error().message;
    EXPECT_EQ(f->sequence, expected);
    EXPECT_EQ(f->camera, "fish");
    EXPECT_GT(f->timestamp_ns, 0);
  }
  EXPECT_EQ(camera->stats().dropped, 6u);
  Result<Frame> none = camera->next_frame(kShortTimeout);
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.error().code, ErrorCode::kTimeout);
  EXPECT_EQ(none.error().message, "camera 'fish' (scripted test sensor): no frame within 30 ms");
}

TEST(Camera, BackpressureKeepsEveryFrame) {
  SensorScript script;
  script.free_running = false;
  auto [camera, sensor] = ready_camera(script);
  camera->set_queue_capacity(2);
  sensor->set_backpressure(true);
  ASSERT_TRUE(camera->start().ok());
  sensor->allow(6);
  for (std::uint64_t expected = 1000; expected < 1006; ++expected) {
    Result<Frame> f = camera->next_frame(kFrameTimeout);
    ASSERT_TRUE(f.ok()) << f.error().message;
    EXPECT_EQ(f->sequence, expected);
  }
  EXPECT_EQ(camera->stats().dropped, 0u);
}

// Longer than any test may run: a bracket that returns did so because it was stopped.
constexpr auto kNeverTimesOut = std::chrono::hours(1);

TEST(Camera, ABracketEndsWithCancelledWhenItsStopIsRequested) {
  SensorScript script;
  script.free_running = false;
  script.metadata = true;
  auto [camera, sensor] = ready_camera(script);
  std::stop_source stop;
  BracketOptions bracket;
  bracket.frame_timeout = kNeverTimesOut;
  bracket.stop = stop.get_token();
  // The first exposure's frame comes; the second's never does, until the stop.
  auto taken = std::async(std::launch::async, [&] { return camera->capture_bracket({500, 1000}, bracket); });
  sensor->allow(1);
  wait_delivered(*camera, 1);
  stop.request_stop();
  Result<std::vector<Frame>> result = taken.get();
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.error().code, ErrorCode::kCancelled) << result.error().message;
  EXPECT_EQ(camera->state(), CameraState::kConfigured) << "the stream started for the bracket is stopped";

  // A stop requested before the bracket: no frame is waited for.
  Result<std::vector<Frame>> again = camera->capture_bracket({500}, bracket);
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.error().code, ErrorCode::kCancelled);
}

// A bracket's frames must be exposed with the exposure they are tagged with: the truth
// of the scripted sensor says what each frame really used.
void expect_bracket_is_true(const ScriptedSensor& sensor, const std::vector<Frame>& frames,
                            const std::vector<double>& requested) {
  ASSERT_EQ(frames.size(), requested.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(frames[i].requested_exposure_us, requested[i]);
    EXPECT_EQ(frames[i].exposure_us, sensor.true_exposure(frames[i].sequence)) << "frame " << i;
    if (i > 0) {
      EXPECT_GT(frames[i].sequence, frames[i - 1].sequence);
    }
  }
}

TEST(Camera, BracketWithoutMetadataWaitsOutTheLatency) {
  for (int latency : {0, 1, 3}) {
    SCOPED_TRACE("latency " + std::to_string(latency));
    SensorScript script;
    script.latency_frames = latency;
    auto [camera, sensor] = ready_camera(script);
    const std::vector<double> requested = {105, 400, 1600, 6400};
    Result<std::vector<Frame>> bracket = camera->capture_bracket(requested);
    ASSERT_TRUE(bracket.ok()) << bracket.error().message;
    expect_bracket_is_true(*sensor, *bracket, requested);
    EXPECT_EQ((*bracket)[0].exposure_us, 110);  // rounded by the sensor to its 10 µs step
    EXPECT_EQ(camera->state(), CameraState::kConfigured);  // streamed just for the bracket
  }
}

TEST(Camera, BracketWithExactSequencesFromTheBackend) {
  SensorScript script;
  script.latency_frames = 2;
  script.exact_sequence = true;
  auto [camera, sensor] = ready_camera(script);
  ASSERT_TRUE(camera->start().ok());
  const std::vector<double> requested = {100, 200, 400};
  Result<std::vector<Frame>> bracket = camera->capture_bracket(requested);
  ASSERT_TRUE(bracket.ok()) << bracket.error().message;
  expect_bracket_is_true(*sensor, *bracket, requested);
  EXPECT_EQ(camera->state(), CameraState::kStreaming);  // the stream goes on
}

TEST(Camera, BracketWithMetadataDiscardsFramesStillReportingTheOldExposure) {
  SensorScript script;
  script.metadata = true;
  script.latency_frames = 1;
  script.stale_metadata_frames = 3;
  CameraOptions options = fisheye_options();
  options.exposure_us = 50;  // a known streaming exposure, so stale metadata reports it
  auto [camera, sensor] = ready_camera(script, options);
  const std::vector<double> requested = {100, 400, 1600};
  Result<std::vector<Frame>> bracket = camera->capture_bracket(requested);
  ASSERT_TRUE(bracket.ok()) << bracket.error().message;
  expect_bracket_is_true(*sensor, *bracket, requested);
  // The stale frames of every exposure were thrown away: discarded by the bracket, or
  // dropped from the queue before it looked at them when the test thread was slow.
  const CameraStats stats = camera->stats();
  EXPECT_GE(stats.discarded + stats.dropped, 3u * 3u);
}

TEST(Camera, BracketFailsWhenTheExposureNeverTakesEffect) {
  SensorScript script;
  script.metadata = true;
  script.stale_metadata_frames = 50;
  CameraOptions options = fisheye_options();
  options.exposure_us = 50;
  auto camera = ready_camera(script, options).camera;
  BracketOptions bracket_options;
  bracket_options.max_settle_frames = 5;
  Result<std::vector<Frame>> bracket = camera->capture_bracket({100, 400}, bracket_options);
  ASSERT_FALSE(bracket.ok());
  EXPECT_EQ(bracket.error().code, ErrorCode::kInvalidFrame);
  EXPECT_THAT(bracket.error().message, HasSubstr("camera 'fish' (scripted test sensor): exposure 100 us"));
  EXPECT_THAT(bracket.error().message, HasSubstr("not applied after 6 frames"));
  EXPECT_EQ(camera->state(), CameraState::kConfigured);
}

TEST(Camera, BracketRejectsBadExposureLists) {
  auto camera = ready_camera({}).camera;
  for (const std::vector<double>& bad : {std::vector<double>{}, {100, 100}, {400, 100}, {-1, 100}}) {
    Result<std::vector<Frame>> r = camera->capture_bracket(bad);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
  }
}

TEST(Camera, StreamingFramesAreTaggedWithTheExposureInEffect) {
  SensorScript script;
  script.latency_frames = 2;
  auto [camera, sensor] = ready_camera(script);
  ASSERT_TRUE(camera->start().ok());
  ASSERT_TRUE(camera->set_exposure(500).ok());
  // Whatever frames come, their tag is what they were taken with.
  for (int i = 0; i < 40; ++i) {
    Result<Frame> f = camera->next_frame(kFrameTimeout);
    ASSERT_TRUE(f.ok()) << f.error().message;
    const double truth = sensor->true_exposure(f->sequence);
    // Tagged frames either carry the new value and were taken with it, or are frames the
    // conservative estimate still credits to the old one (0: the camera's own setting).
    if (f->exposure_us == 500) {
      EXPECT_EQ(truth, 500) << "sequence " << f->sequence;
    }
  }
  Result<Frame> late = camera->next_frame(kFrameTimeout);
  ASSERT_TRUE(late.ok());
  EXPECT_EQ(late->exposure_us, 500);
  EXPECT_EQ(late->requested_exposure_us, 500);
}

TEST(Camera, InvalidFrameIsReportedAndTheStreamGoesOn) {
  SensorScript script;
  script.free_running = false;
  script.invalid_at = 1;
  auto [camera, sensor] = ready_camera(script);
  ASSERT_TRUE(camera->start().ok());
  sensor->allow(3);
  ASSERT_TRUE(camera->next_frame(kFrameTimeout).ok());
  Result<Frame> bad = camera->next_frame(kFrameTimeout);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidFrame);
  EXPECT_EQ(bad.error().message,
            "camera 'fish' (scripted test sensor): frame 1001 is 64x48 mono8 (64x47 pixels), configured 64x48 mono8");
  Result<Frame> next = camera->next_frame(kFrameTimeout);
  ASSERT_TRUE(next.ok()) << next.error().message;
  EXPECT_EQ(next->sequence, 1002u);
  EXPECT_EQ(camera->stats().invalid, 1u);
}

TEST(Camera, DisconnectEndsTheStreamAfterTheQueuedFrames) {
  SensorScript script;
  script.free_running = false;
  script.disconnect_at = 2;
  auto [camera, sensor] = ready_camera(script);
  ASSERT_TRUE(camera->start().ok());
  sensor->allow(5);
  ASSERT_TRUE(camera->next_frame(kFrameTimeout).ok());
  ASSERT_TRUE(camera->next_frame(kFrameTimeout).ok());
  for (int i = 0; i < 2; ++i) {
    Result<Frame> gone = camera->next_frame(kFrameTimeout);
    ASSERT_FALSE(gone.ok());
    EXPECT_EQ(gone.error().code, ErrorCode::kDisconnected);
    EXPECT_EQ(gone.error().message, "camera 'fish' (scripted test sensor): device unplugged");
  }
  camera->stop();
  EXPECT_EQ(camera->state(), CameraState::kConfigured);
}

TEST(Camera, SequenceGapsCountAsLostFrames) {
  SensorScript script;
  script.free_running = false;
  script.skip_at = 2;
  auto [camera, sensor] = ready_camera(script);
  ASSERT_TRUE(camera->start().ok());
  sensor->allow(4);
  std::vector<std::uint64_t> sequences;
  for (int i = 0; i < 4; ++i) {
    Result<Frame> f = camera->next_frame(kFrameTimeout);
    ASSERT_TRUE(f.ok());
    sequences.push_back(f->sequence);
  }
  EXPECT_EQ(sequences, (std::vector<std::uint64_t>{1000, 1001, 1003, 1004}));
  EXPECT_EQ(camera->stats().lost, 1u);
}

TEST(Camera, ControlsAndPositions) {
  auto camera = ready_camera({}).camera;
  Status gain = camera->set_gain(2.0);
  ASSERT_FALSE(gain.ok());
  EXPECT_EQ(gain.error().code, ErrorCode::kUnsupported);
  EXPECT_EQ(gain.error().message, "camera 'fish' (scripted test sensor): unsupported control: gain");
  EXPECT_FALSE(camera->set_exposure(0).ok());

  SensorScript with_gain;
  with_gain.gain_control = true;
  auto gained = ready_camera(with_gain).camera;
  ASSERT_TRUE(gained->set_gain(2.0).ok());
  ASSERT_TRUE(gained->start().ok());
  Result<Frame> f = gained->next_frame(kFrameTimeout);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->gain, 2.0);

  EXPECT_EQ(camera->position(), nullptr);
  ASSERT_TRUE(camera->select_position("C2").ok());
  ASSERT_NE(camera->position(), nullptr);
  EXPECT_EQ(camera->position()->position_m[0], 0.25);
  Status bad = camera->select_position("C3");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().message,
            "camera 'fish' (scripted test sensor): has no capture position 'C3' (configured: C1, C2)");
}

TEST(CameraRegistry, BuildsRegisteredBackendsAndNamesMissingOnes) {
  CameraOptions options = fisheye_options();
  options.driver = DriverKind::kSim;
  CameraFactory previous = register_backend(DriverKind::kSim, [](const CameraOptions& o) {
    return Result<std::unique_ptr<Camera>>(scripted_camera(o).camera);
  });
  Result<std::unique_ptr<Camera>> made = make_camera(options);
  ASSERT_TRUE(made.ok()) << made.error().message;
  EXPECT_EQ((*made)->name(), "fish");
  EXPECT_EQ((*made)->state(), CameraState::kClosed);
  ASSERT_TRUE((*made)->open_and_configure().ok());
  EXPECT_THAT(registered_backends(), ::testing::Contains(DriverKind::kSim));

  CameraOptions bad = options;
  bad.gain = -1;
  Result<std::unique_ptr<Camera>> invalid = make_camera(bad);
  ASSERT_FALSE(invalid.ok());
  EXPECT_EQ(invalid.error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(invalid.error().message, "camera 'fish': gain: must be in (0, 10000], is -1");

  register_backend(DriverKind::kSim, nullptr);
  Result<std::unique_ptr<Camera>> missing = make_camera(options);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, ErrorCode::kUnsupported);
  EXPECT_EQ(missing.error().message, "camera 'fish': the 'sim' backend is not built into this omnilux");
  register_backend(DriverKind::kSim, previous);
}

}  // namespace
}  // namespace omnilux
