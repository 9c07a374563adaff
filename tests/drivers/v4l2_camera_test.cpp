// The V4L2 backend against an emulated capture device (tests/drivers/v4l2_emulator.h).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <linux/videodev2.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "drivers/camera.h"
#include "drivers/v4l2/v4l2_camera.h"
#include "tests/drivers/v4l2_emulator.h"

namespace omnilux {
namespace {

using omnilux::testing::EmulatedV4l2Config;
using omnilux::testing::EmulatedV4l2Device;
using ::testing::HasSubstr;
using namespace std::chrono_literals;

// The emulated sensor delivers a frame every 2 ms; a loaded 2-core CI machine may stall
// the test for a long while, never for this long unless something is broken.
constexpr auto kFrameTimeout = 2000ms;
// JPEG at quality 98 of a smooth image: mean absolute error well under 2 levels.
constexpr double kJpegMeanAbsError = 2.0;

CameraOptions viewport(PixelFormat format, int width = 0, int height = 0) {
  CameraOptions o;
  o.name = "viewport";
  o.role = CameraRole::kViewport;
  o.driver = DriverKind::kV4l2;
  o.device = "/dev/video7";
  o.pixel_format = format;
  o.width = width;
  o.height = height;
  o.exposure_us = 1000;
  return o;
}

// The value the emulated sensor writes for `scene` at an exposure and unity gain: the red
// channel (and luma); green is half, blue a quarter.
int expected_level(double scene, double exposure_us) {
  return static_cast<int>(std::min(255.0, std::round(scene * exposure_us / 1000.0)));
}

struct Rig {
  std::shared_ptr<EmulatedV4l2Device> device;
  std::unique_ptr<Camera> camera;
};

Rig make_rig(EmulatedV4l2Config config, CameraOptions options, V4l2Options v4l2 = {}) {
  Rig rig;
  rig.device = std::make_shared<EmulatedV4l2Device>(std::move(config));
  rig.camera = make_v4l2_camera(options, v4l2, rig.device);
  return rig;
}

TEST(V4l2Camera, NegotiationAdjustsToTheNearestSizeAndPadsRows) {
  EmulatedV4l2Config config;
  config.stride_alignment = 128;  // 320 RGB pixels are 960 bytes: rows of 1024
  Rig rig = make_rig(config, viewport(PixelFormat::kRgb8, 300, 200));
  ASSERT_TRUE(rig.camera->open().ok());
  StreamConfig requested = StreamConfig::from_options(rig.camera->options());
  requested.exposure_us = 1234;
  const ConfigCheck check = rig.camera->validate(requested);
  ASSERT_EQ(check.status, ConfigStatus::kAdjusted) << check.message;
  EXPECT_EQ(check.config.width, 320);
  EXPECT_EQ(check.config.height, 240);
  EXPECT_DOUBLE_EQ(check.config.exposure_us, 1200);  // 100 µs steps
  EXPECT_THAT(check.message, HasSubstr("width 300 -> 320"));

  ASSERT_TRUE(rig.camera->configure(requested).ok());
  ASSERT_TRUE(rig.camera->start().ok());
  Result<Frame> frame = rig.camera->next_frame(kFrameTimeout);
  ASSERT_TRUE(frame.ok()) << frame.error().message;
  EXPECT_EQ(frame->image.cols, 320);
  EXPECT_EQ(frame->image.type(), CV_8UC3);
  EXPECT_EQ(rig.device->current_fourcc(), V4L2_PIX_FMT_RGB24);
  // Padding bytes must not shift rows: the last row's last pixel is the scene's.
  const int x = 319, y = 239;
  const cv::Vec3b p = frame->image.at<cv::Vec3b>(y, x);
  const int level = expected_level(rig.device->scene(x, y), rig.device->applied_exposure_us(frame->sequence));
  EXPECT_EQ(p[0], level);      // R
  EXPECT_EQ(p[1], level / 2);  // G
  EXPECT_EQ(p[2], level / 4);  // B
  rig.camera->close();
  EXPECT_TRUE(rig.device->all_unmapped());
}

struct FormatCase {
  const char* label;
  std::vector<std::uint32_t> device_formats;
  PixelFormat format;
  std::uint32_t fourcc;  // what the backend must choose
};

class V4l2Formats : public ::testing::TestWithParam<FormatCase> {};

TEST_P(V4l2Formats, DeliversThePixelsOfTheAppliedExposure) {
  const FormatCase& c = GetParam();
  EmulatedV4l2Config config;
  config.formats = c.device_formats;
  Rig rig = make_rig(config, viewport(c.format, 320, 240));
  ASSERT_TRUE(rig.camera->open_and_configure().ok());
  ASSERT_TRUE(rig.camera->start().ok());
  Result<Frame> frame = rig.camera->next_frame(kFrameTimeout);
  ASSERT_TRUE(frame.ok()) << frame.error().message;
  EXPECT_EQ(rig.device->current_fourcc(), c.fourcc);
  ASSERT_EQ(frame->pixel_format, c.format);
  ASSERT_EQ(frame->image.type(), pixel_format_cv_type(c.format));
  const double exposure = rig.device->applied_exposure_us(frame->sequence);
  EXPECT_DOUBLE_EQ(frame->exposure_us, exposure);

  double abs_error = 0;
  int samples = 0;
  for (int y = 0; y < 240; y += 7) {
    for (int x = 0; x < 320; x += 5) {
      const int level = expected_level(rig.device->scene(x, y), exposure);
      const cv::Mat& im = frame->image;
      switch (c.format) {
        case PixelFormat::kRgb8: {
          const cv::Vec3b p = im.at<cv::Vec3b>(y, x);
          abs_error += std::abs(p[0] - level) + std::abs(p[1] - level / 2) + std::abs(p[2] - level / 4);
          samples += 3;
          break;
        }
        case PixelFormat::kBgr8: {
          const cv::Vec3b p = im.at<cv::Vec3b>(y, x);
          abs_error += std::abs(p[2] - level) + std::abs(p[1] - level / 2) + std::abs(p[0] - level / 4);
          samples += 3;
          break;
        }
        case PixelFormat::kYuyv: {
          const cv::Vec2b p = im.at<cv::Vec2b>(y, x);
          abs_error += std::abs(p[0] - level) + std::abs(p[1] - 128);
          samples += 2;
          break;
        }
        default:
          abs_error += std::abs(im.at<unsigned char>(y, x) - level);
          samples += 1;
      }
    }
  }
  const double tolerance = c.fourcc == V4L2_PIX_FMT_MJPEG ? kJpegMeanAbsError : 0.0;
  EXPECT_LE(abs_error / samples, tolerance);
}

INSTANTIATE_TEST_SUITE_P(
    , V4l2Formats,
    ::testing::Values(FormatCase{"yuyv", {}, PixelFormat::kYuyv, V4L2_PIX_FMT_YUYV},
                      FormatCase{"grey", {}, PixelFormat::kMono8, V4L2_PIX_FMT_GREY},
                      FormatCase{"rgb24", {}, PixelFormat::kRgb8, V4L2_PIX_FMT_RGB24},
                      FormatCase{"bgr24", {}, PixelFormat::kBgr8, V4L2_PIX_FMT_BGR24},
                      FormatCase{"bgr24_for_rgb", {V4L2_PIX_FMT_BGR24}, PixelFormat::kRgb8, V4L2_PIX_FMT_BGR24},
                      FormatCase{"bayer", {}, PixelFormat::kBayerRg8, V4L2_PIX_FMT_SRGGB8},
                      FormatCase{"mjpeg", {V4L2_PIX_FMT_MJPEG}, PixelFormat::kRgb8, V4L2_PIX_FMT_MJPEG}),
    [](const ::testing::TestParamInfo<FormatCase>& info) { return std::string(info.param.label); });

TEST(V4l2Camera, YuyvIsConvertedToGreyRgbForAnRgbRequest) {
  EmulatedV4l2Config config;
  config.formats = {V4L2_PIX_FMT_YUYV};
  CameraOptions o = viewport(PixelFormat::kRgb8, 320, 240);
  o.exposure_us = 20000;  // levels 10 to 160: above the black level of video-range YUV
  Rig rig = make_rig(config, o);
  ASSERT_TRUE(rig.camera->open_and_configure().ok());
  ASSERT_TRUE(rig.camera->start().ok());
  Result<Frame> frame = rig.camera->next_frame(kFrameTimeout);
  ASSERT_TRUE(frame.ok()) << frame.error().message;
  // Chroma is neutral (U = V = 128): every converted pixel is grey, and brighter where
  // the scene's luma is.
  const cv::Vec3b dark = frame->image.at<cv::Vec3b>(200, 5);
  const cv::Vec3b bright = frame->image.at<cv::Vec3b>(72, 224);  // inside the disc
  EXPECT_EQ(dark[0], dark[1]);
  EXPECT_EQ(dark[1], dark[2]);
  EXPECT_GT(bright[0], dark[0]);
}

TEST(V4l2Camera, RefusesAFormatTheDeviceCannotDeliver) {
  EmulatedV4l2Config config;
  config.formats = {V4L2_PIX_FMT_MJPEG};
  Rig rig = make_rig(config, viewport(PixelFormat::kMono16, 320, 240));
  Status s = rig.camera->open_and_configure();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kUnsupported);
  EXPECT_THAT(s.error().message, HasSubstr("no device format delivers mono16 (the device offers MJPG)"));
}

TEST(V4l2Camera, WorksWithoutTryFmtAndWithFewerBuffersThanAsked) {
  EmulatedV4l2Config config;
  config.implements_try_fmt = false;
  config.max_buffers = 2;
  V4l2Options v4l2;
  v4l2.buffer_count = 6;
  Rig rig = make_rig(config, viewport(PixelFormat::kMono8, 640, 480), v4l2);
  ASSERT_TRUE(rig.camera->open_and_configure().ok());
  ASSERT_TRUE(rig.camera->start().ok());
  for (int i = 0; i < 5; ++i) {
    Result<Frame> frame = rig.camera->next_frame(kFrameTimeout);
    ASSERT_TRUE(frame.ok()) << frame.error().message;
    EXPECT_EQ(frame->width, 640);
  }
}

TEST(V4l2Camera, ABufferPoolOfOneIsRefused) {
  EmulatedV4l2Config config;
  config.max_buffers = 1;
  Rig rig = make_rig(config, viewport(PixelFormat::kMono8, 320, 240));
  ASSERT_TRUE(rig.camera->open_and_configure().ok());
  Status s = rig.camera->start();
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.error().message, HasSubstr("granted 1 buffer(s); streaming needs 2"));
  EXPECT_TRUE(rig.device->all_unmapped());
}

TEST(V4l2Camera, MissingDeviceNamesThePath) {
  Rig rig = make_rig({}, viewport(PixelFormat::kMono8));
  CameraOptions o = viewport(PixelFormat::kMono8);
  o.device = "/dev/video42";
  auto camera = make_v4l2_camera(o, {}, rig.device);
  Status s = camera->open();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kNotFound);
  EXPECT_THAT(s.error().message, HasSubstr("cannot open /dev/video42"));
}

// Bracket frames carry the exposure the sensor really applied, though it takes effect
// frames after it was set and buffers already captured still hold the old one.
TEST(V4l2Camera, BracketFramesCarryTheAppliedExposure) {
  for (int device_latency : {0, 1, 2}) {
    SCOPED_TRACE("device latency " + std::to_string(device_latency));
    EmulatedV4l2Config config;
    config.exposure_latency_frames = device_latency;
    V4l2Options v4l2;
    v4l2.exposure_latency_frames = 2;
    CameraOptions o = viewport(PixelFormat::kMono8, 320, 240);
    o.role = CameraRole::kFisheye;
    Rig rig = make_rig(config, o, v4l2);
    ASSERT_TRUE(rig.camera->open_and_configure().ok());
    const std::vector<double> exposures = {200, 800, 3200, 12800};
    BracketOptions bracket;
    bracket.frame_timeout = kFrameTimeout;
    Result<std::vector<Frame>> frames = rig.camera->capture_bracket(exposures, bracket);
    ASSERT_TRUE(frames.ok()) << frames.error().message;
    ASSERT_EQ(frames->size(), exposures.size());
    for (std::size_t i = 0; i < exposures.size(); ++i) {
      const Frame& f = (*frames)[i];
      EXPECT_DOUBLE_EQ(f.requested_exposure_us, exposures[i]);
      EXPECT_DOUBLE_EQ(f.exposure_us, exposures[i]);
      EXPECT_DOUBLE_EQ(rig.device->applied_exposure_us(f.sequence), exposures[i]) << "frame " << f.sequence;
      const int x = 10, y = 10;
      EXPECT_EQ(f.image.at<unsigned char>(y, x), expected_level(rig.device->scene(x, y), exposures[i]));
    }
  }
}

TEST(V4l2Camera, SpuriousWakeupsAreRetried) {
  Rig rig = make_rig({}, viewport(PixelFormat::kMono8, 320, 240));
  ASSERT_TRUE(rig.camera->open_and_configure().ok());
  rig.device->spurious_wakeups(5);
  ASSERT_TRUE(rig.camera->start().ok());
  for (int i = 0; i < 3; ++i) {
    Result<Frame> frame = rig.camera->next_frame(kFrameTimeout);
    ASSERT_TRUE(frame.ok()) << frame.error().message;
  }
}

TEST(V4l2Camera, ShortAndFlaggedBuffersAreInvalidFramesAndTheStreamGoesOn) {
  Rig rig = make_rig({}, viewport(PixelFormat::kMono8, 320, 240));
  ASSERT_TRUE(rig.camera->open_and_configure().ok());
  rig.device->short_frame_at(1);
  rig.device->error_flag_at(2);
  ASSERT_TRUE(rig.camera->start().ok());
  std::vector<std::string> errors;
  int good = 0;
  while (good < 3) {
    Result<Frame> frame = rig.camera->next_frame(kFrameTimeout);
    if (frame.ok()) {
      ++good;
      continue;
    }
    ASSERT_EQ(frame.error().code, ErrorCode::kInvalidFrame) << frame.error().message;
    errors.push_back(frame.error().message);
  }
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_THAT(errors[0], HasSubstr("short GREY 320x240 buffer: 38400 of 76800 bytes"));
  EXPECT_THAT(errors[1], HasSubstr("corrupt frame 2: the driver flagged it"));
}

TEST(V4l2Camera, ABracketWithACorruptFrameFails) {
  CameraOptions o = viewport(PixelFormat::kMono8, 320, 240);
  Rig rig = make_rig({}, o);
  ASSERT_TRUE(rig.camera->open_and_configure().ok());
  // Every frame from the fourth on, for the 8 s that the 500 Hz device streams them: a
  // slow run (sanitizers, a loaded machine) drops frames and must still meet a short one.
  constexpr std::uint64_t kShortFramesEnd = 4096;
  for (std::uint64_t s = 3; s < kShortFramesEnd; ++s) rig.device->short_frame_at(s);
  Result<std::vector<Frame>> frames = rig.camera->capture_bracket({200, 800, 3200});
  ASSERT_FALSE(frames.ok());
  EXPECT_EQ(frames.error().code, ErrorCode::kInvalidFrame);
  EXPECT_THAT(frames.error().message, HasSubstr("short GREY"));
}

TEST(V4l2Camera, UnplugMidBracketIsADisconnect) {
  CameraOptions o = viewport(PixelFormat::kMono8, 320, 240);
  V4l2Options v4l2;
  v4l2.exposure_latency_frames = 4;  // a bracket of 8 takes 40+ frames, 80+ ms
  Rig rig = make_rig({}, o, v4l2);
  ASSERT_TRUE(rig.camera->open_and_configure().ok());
  ASSERT_TRUE(rig.camera->start().ok());
  std::thread unplug([&] {
    std::this_thread::sleep_for(20ms);
    rig.device->unplug();
  });
  Result<std::vector<Frame>> frames =
      rig.camera->capture_bracket({100, 200, 400, 800, 1600, 3200, 6400, 12800});
  unplug.join();
  ASSERT_FALSE(frames.ok());
  EXPECT_EQ(frames.error().code, ErrorCode::kDisconnected) << frames.error().message;
  EXPECT_THAT(frames.error().message, HasSubstr("unplugged"));
  EXPECT_THAT(frames.error().message, HasSubstr("camera 'viewport'"));
  rig.camera->close();  // must not hang or fail on a dead device
}

TEST(V4l2Camera, AStalledSensorTimesOut) {
  Rig rig = make_rig({}, viewport(PixelFormat::kMono8, 320, 240));
  ASSERT_TRUE(rig.camera->open_and_configure().ok());
  rig.device->stall(true);
  BracketOptions bracket;
  bracket.frame_timeout = 100ms;
  Result<std::vector<Frame>> frames = rig.camera->capture_bracket({200, 800}, bracket);
  ASSERT_FALSE(frames.ok());
  EXPECT_EQ(frames.error().code, ErrorCode::kTimeout);
  EXPECT_THAT(frames.error().message, HasSubstr("no frame within 100 ms"));
}

TEST(V4l2Camera, AnExposureTheDeviceIgnoresIsReported) {
  Rig rig = make_rig({}, viewport(PixelFormat::kMono8, 320, 240));
  ASSERT_TRUE(rig.camera->open_and_configure().ok());
  rig.device->ignore_exposure(true);
  Result<std::vector<Frame>> frames = rig.camera->capture_bracket({200, 800});
  ASSERT_FALSE(frames.ok());
  EXPECT_THAT(frames.error().message, HasSubstr("exposure not applied: set 200 us, the device reports 1000 us"));
}

TEST(V4l2Camera, GainIsRelativeToTheControlDefault) {
  CameraOptions o = viewport(PixelFormat::kMono8, 320, 240);
  o.gain = 2.0;
  Rig rig = make_rig({}, o);  // default 32: gain 2 is 64
  ASSERT_TRUE(rig.camera->open_and_configure().ok());
  EXPECT_DOUBLE_EQ(rig.camera->configuration().gain, 2.0);
  ASSERT_TRUE(rig.camera->start().ok());
  Result<Frame> frame = rig.camera->next_frame(kFrameTimeout);
  ASSERT_TRUE(frame.ok()) << frame.error().message;
  EXPECT_DOUBLE_EQ(frame->gain, 2.0);
  const int x = 3, y = 3;
  EXPECT_EQ(frame->image.at<unsigned char>(y, x),
            expected_level(rig.device->scene(x, y) * 2.0, rig.device->applied_exposure_us(frame->sequence)));
}

TEST(V4l2Camera, ListsTheEmulatedDevice) {
  EmulatedV4l2Device device;
  Result<DeviceInfo> info = query_v4l2_device(device, "/dev/video7");
  ASSERT_TRUE(info.ok()) << info.error().message;
  EXPECT_EQ(info->model, "Emulated UVC Camera");
  EXPECT_THAT(info->formats, ::testing::ElementsAre("YUYV", "MJPG", "GREY", "RGB3", "BGR3", "RGGB"));
  EXPECT_DOUBLE_EQ(info->exposure_min_us, 100);
  EXPECT_DOUBLE_EQ(info->exposure_max_us, 200000);
  EXPECT_DOUBLE_EQ(info->gain_min, 0);
  EXPECT_DOUBLE_EQ(info->gain_max, 255.0 / 32);
}

}  // namespace
}  // namespace omnilux
