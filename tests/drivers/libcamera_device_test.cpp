// The libcamera backend against a real camera, when libcamera sees one.
#include <gtest/gtest.h>

#include <chrono>

#include "drivers/camera.h"
#include "drivers/libcamera/libcamera_camera.h"

namespace omnilux {
namespace {

using namespace std::chrono_literals;

// Sensors quantise the exposure to lines: a few per cent at the shortest exposures.
constexpr double kLineQuantisationRel = 0.05;

TEST(LibcameraDevice, BracketFramesReportTheirExposure) {
  Result<std::vector<DeviceInfo>> devices = list_libcamera_devices();
  if (!devices.ok()) GTEST_SKIP() << devices.error().message;
  if (devices->empty()) GTEST_SKIP() << "libcamera sees no camera";
  CameraOptions o;
  o.name = "device";
  o.driver = DriverKind::kLibcamera;
  o.device = devices->front().id;
  o.pixel_format = PixelFormat::kRgb8;
  auto camera = make_libcamera_camera(o);
  Status s = camera->open_and_configure();
  ASSERT_TRUE(s.ok()) << s.error().message;
  BracketOptions bracket;
  bracket.frame_timeout = 5000ms;
  const std::vector<double> exposures = {1000, 4000, 16000};
  Result<std::vector<Frame>> frames = camera->capture_bracket(exposures, bracket);
  ASSERT_TRUE(frames.ok()) << frames.error().message;
  for (std::size_t i = 0; i < exposures.size(); ++i) {
    EXPECT_NEAR((*frames)[i].exposure_us, exposures[i], kLineQuantisationRel * exposures[i]);
  }
}

TEST(LibcameraDevice, MissingCameraIsNotFound) {
  Result<std::vector<DeviceInfo>> devices = list_libcamera_devices();
  if (!devices.ok()) GTEST_SKIP() << devices.error().message;
  CameraOptions o;
  o.name = "device";
  o.driver = DriverKind::kLibcamera;
  o.device = "/base/no/such/camera";
  auto camera = make_libcamera_camera(o);
  Status s = camera->open();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kNotFound);
  EXPECT_NE(s.error().message.find("libcamera has no camera '/base/no/such/camera'"), std::string::npos);
}

}  // namespace
}  // namespace omnilux
