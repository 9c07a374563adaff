// The Aravis backend against Aravis's own simulated cameras: the in-process Fake
// interface and the GigE Vision fake camera on 127.0.0.1 (opened by address, so no
// discovery broadcast leaves the loopback interface).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "drivers/aravis/aravis_camera.h"
#include "drivers/aravis/aravis_fake.h"
#include "drivers/camera.h"

namespace omnilux {
namespace {

using ::testing::AnyOf;
using ::testing::HasSubstr;
using namespace std::chrono_literals;

// A triggered fake frame arrives within two ticks of its 25 Hz (or 100 Hz) trigger
// check; a loaded 2-core CI machine may add a second, never this much.
constexpr auto kFrameTimeout = 3000ms;

CameraOptions fisheye(const std::string& device, int width, int height) {
  return aravis_fake_fisheye_options(device, width, height);
}

BracketOptions bracket_options() {
  BracketOptions b;
  b.frame_timeout = kFrameTimeout;
  return b;
}

TEST(AravisFake, BracketFramesMatchTheRampAtTheirExposure) {
  auto camera = make_aravis_camera(fisheye(kAravisFakeDeviceId, 64, 48));
  Status s = camera->open_and_configure();
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_TRUE(camera->capabilities().exposure_metadata);  // software trigger: exact tags
  ASSERT_TRUE(camera->start().ok());
  ASSERT_TRUE(camera->next_frame(kFrameTimeout).ok());
  const std::vector<double> exposures = {1000, 4000, 16000, 64000};
  Result<std::vector<Frame>> frames = camera->capture_bracket(exposures, bracket_options());
  ASSERT_TRUE(frames.ok()) << frames.error().message;
  ASSERT_EQ(frames->size(), exposures.size());
  for (std::size_t i = 0; i < exposures.size(); ++i) {
    const Frame& f = (*frames)[i];
    EXPECT_DOUBLE_EQ(f.exposure_us, exposures[i]);
    EXPECT_EQ(aravis_ramp_mismatches(f), 0) << "frame " << f.sequence << " at " << exposures[i] << " us";
  }
  // One triggered frame per exposure: consecutive device frames. A machine that stalls
  // the test for a frame period lets an idle trigger in between, at most one per exposure;
  // a free-running camera would need latency + 2 = 4 frames per exposure.
  const std::uint64_t span = frames->back().sequence - frames->front().sequence;
  EXPECT_LE(span, 2 * exposures.size() - 1);
}

TEST(AravisFake, NegotiationClampsAndRefusesMissingFormats) {
  auto camera = make_aravis_camera(fisheye(kAravisFakeDeviceId, 64, 48));
  ASSERT_TRUE(camera->open().ok());
  StreamConfig c = StreamConfig::from_options(camera->options());
  c.exposure_us = 2;  // the fake's minimum is 10 µs
  ConfigCheck check = camera->validate(c);
  ASSERT_EQ(check.status, ConfigStatus::kAdjusted) << check.message;
  EXPECT_DOUBLE_EQ(check.config.exposure_us, 10);
  c.pixel_format = PixelFormat::kYuyv;
  check = camera->validate(c);
  ASSERT_EQ(check.status, ConfigStatus::kInvalid);
  EXPECT_THAT(check.message, HasSubstr("pixel format yuyv is not offered (the camera has"));
  EXPECT_THAT(check.message, HasSubstr("Mono8"));
}

TEST(AravisGv, AnAddressWithoutACameraIsNotFound) {
  // Holding the fake server's lock keeps other processes' fake cameras off 127.0.0.1.
  Result<std::unique_ptr<AravisGvFakeServer>> server = AravisGvFakeServer::start("GV01");
  ASSERT_TRUE(server.ok()) << server.error().message;
  (*server)->stop();
  auto camera = make_aravis_camera(fisheye("127.0.0.1", 64, 48));
  Status s = camera->open();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kNotFound);
  EXPECT_THAT(s.error().message, HasSubstr("cannot open Aravis device '127.0.0.1'"));
}

// ---- the GigE Vision fake camera ---------------------------------------------------------

// Frames whose brightness follows the exposure the sensor used: the truth of each frame.
int scene_level(int x, int y, double exposure_us) {
  const double radiance = 0.5 + 0.05 * x + 0.02 * y;  // per ms of exposure
  return static_cast<int>(std::min(255.0, std::floor(radiance * exposure_us / 1000.0)));
}

void fill_scene(const AravisFakeFrame& f) {
  for (int y = 0; y < f.height; ++y) {
    for (int x = 0; x < f.width; ++x) f.data[y * f.width + x] = static_cast<unsigned char>(scene_level(x, y, f.exposure_us));
  }
}

int scene_mismatches(const Frame& f) {
  int n = 0;
  for (int y = 0; y < f.height; ++y) {
    for (int x = 0; x < f.width; ++x) n += f.image.at<unsigned char>(y, x) != scene_level(x, y, f.exposure_us);
  }
  return n;
}

std::unique_ptr<AravisGvFakeServer> start_server(double loss) {
  Result<std::unique_ptr<AravisGvFakeServer>> server = AravisGvFakeServer::start("GV01", loss, 7);
  EXPECT_TRUE(server.ok()) << server.error().message;
  if (!server.ok()) return nullptr;
  (*server)->set_trigger_frequency(100);
  (*server)->set_fill(fill_scene);
  return std::move(server).value();
}

class AravisGvLoss : public ::testing::TestWithParam<double> {};

// 64 × 32 mono8 frames are two data packets plus leader and trailer: at 5 % loss four in
// five arrive whole, and a run of eight lost frames (the error threshold) is a 1-in-10⁶
// event for a seeded run.
TEST_P(AravisGvLoss, BracketsThroughTheNetworkCarryTheAppliedExposure) {
  const double loss = GetParam();
  auto server = start_server(loss);
  ASSERT_TRUE(server);
  auto camera = make_aravis_camera(fisheye(server->device_id(), 64, 32));
  Status s = camera->open_and_configure();
  ASSERT_TRUE(s.ok()) << s.error().message;
  const std::vector<double> exposures = {500, 1000, 2000, 4000, 8000, 16000};
  for (int repeat = 0; repeat < 5; ++repeat) {
    Result<std::vector<Frame>> frames = camera->capture_bracket(exposures, bracket_options());
    ASSERT_TRUE(frames.ok()) << frames.error().message;
    ASSERT_EQ(frames->size(), exposures.size());
    for (std::size_t i = 0; i < exposures.size(); ++i) {
      EXPECT_DOUBLE_EQ((*frames)[i].exposure_us, exposures[i]);
      EXPECT_EQ(scene_mismatches((*frames)[i]), 0) << "exposure " << exposures[i];
    }
  }
  const AravisTransportStats t = aravis_transport_stats(*camera);
  if (loss == 0) {
    EXPECT_EQ(t.lost_buffers, 0u);
  }
  if (loss >= 0.05) {
    EXPECT_GT(t.lost_buffers, 0u);
  }
  camera->close();
}

INSTANTIATE_TEST_SUITE_P(, AravisGvLoss, ::testing::Values(0.0, 0.01, 0.05),
                         [](const ::testing::TestParamInfo<double>& info) {
                           return "loss" + std::to_string(static_cast<int>(std::lround(info.param * 100)));
                         });

TEST(AravisGv, TotalPacketLossIsAClearError) {
  auto server = start_server(1.0);
  ASSERT_TRUE(server);
  AravisOptions aravis;
  aravis.max_consecutive_lost = 3;
  aravis.trigger_timeout = 200ms;  // three lost frames well within the frame timeout
  auto camera = make_aravis_camera(fisheye(server->device_id(), 64, 32), aravis);
  ASSERT_TRUE(camera->open_and_configure().ok());
  Result<std::vector<Frame>> frames = camera->capture_bracket({500, 1000}, bracket_options());
  ASSERT_FALSE(frames.ok());
  EXPECT_EQ(frames.error().code, ErrorCode::kInvalidFrame);
  EXPECT_THAT(frames.error().message, HasSubstr("3 frames lost in a row"));
}

TEST(AravisGv, AnExposureTheCameraRevertsIsAnError) {
  auto server = start_server(0);
  ASSERT_TRUE(server);
  AravisGvFakeServer* raw = server.get();
  // A camera that takes the new value, exposes with its old one and reverts the register.
  server->set_fill([raw](const AravisFakeFrame& f) {
    AravisFakeFrame stuck = f;
    stuck.exposure_us = 1000;
    fill_scene(stuck);
    raw->write_exposure_register(1000);
  });
  auto camera = make_aravis_camera(fisheye(server->device_id(), 64, 32));
  ASSERT_TRUE(camera->open_and_configure().ok());
  Result<std::vector<Frame>> frames = camera->capture_bracket({500, 4000}, bracket_options());
  ASSERT_FALSE(frames.ok());
  EXPECT_EQ(frames.error().code, ErrorCode::kInvalidFrame);
  EXPECT_THAT(frames.error().message, HasSubstr("exposure not applied"));
  EXPECT_THAT(frames.error().message, HasSubstr("the camera reports 1000 us"));
}

TEST(AravisGv, DisconnectMidBracketFailsAndTheCameraReconnects) {
  auto server = start_server(0);
  ASSERT_TRUE(server);
  std::mutex m;
  std::condition_variable cv;
  int filled = 0;
  server->set_fill([&](const AravisFakeFrame& f) {
    fill_scene(f);
    std::lock_guard lock(m);
    ++filled;
    cv.notify_all();
  });
  AravisOptions aravis;
  aravis.reconnect_attempts = 8;
  auto camera = make_aravis_camera(fisheye(server->device_id(), 64, 32), aravis);
  ASSERT_TRUE(camera->open_and_configure().ok());
  ASSERT_TRUE(camera->start().ok());
  {
    std::unique_lock lock(m);
    cv.wait_for(lock, kFrameTimeout, [&] { return filled >= 1; });
  }
  // The camera vanishes after the bracket's second frame and is back 3.5 s later, after
  // Aravis has given up on its control requests (2.5 s of retries).
  std::thread outage([&] {
    {
      std::unique_lock lock(m);
      const int start = filled;
      cv.wait_for(lock, kFrameTimeout, [&] { return filled >= start + 2; });
    }
    server->stop();
    std::this_thread::sleep_for(3500ms);
    EXPECT_TRUE(server->restart().ok());
    server->set_fill(fill_scene);
  });
  BracketOptions b;
  b.frame_timeout = 15000ms;  // long enough to see the backend's own verdict
  Result<std::vector<Frame>> frames = camera->capture_bracket({500, 1000, 2000, 4000, 8000, 16000, 32000}, b);
  outage.join();
  ASSERT_FALSE(frames.ok());
  EXPECT_THAT(frames.error().message, HasSubstr("control channel lost"));
  // The stream goes on once reconnected, with the configuration applied again. The one
  // bracket that meets the gap left in the frame queue fails too, never a later one.
  constexpr int kBracketsThatMayMeetTheGap = 1;
  Result<std::vector<Frame>> again = camera->capture_bracket({500, 2000}, b);
  for (int i = 0; i < kBracketsThatMayMeetTheGap && !again.ok(); ++i) {
    EXPECT_THAT(again.error().message, HasSubstr("control channel lost"));
    again = camera->capture_bracket({500, 2000}, b);
  }
  ASSERT_TRUE(again.ok()) << again.error().message;
  EXPECT_EQ(scene_mismatches((*again)[1]), 0);
  EXPECT_EQ(aravis_transport_stats(*camera).reconnects, 1u);
  camera->close();
}

}  // namespace
}  // namespace omnilux
