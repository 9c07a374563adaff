// The V4L2 backend against a real /dev/video* capture device, when the machine has one.
#include <gtest/gtest.h>

#include <chrono>

#include "drivers/camera.h"
#include "drivers/v4l2/v4l2_camera.h"

namespace omnilux {
namespace {

using namespace std::chrono_literals;

TEST(V4l2Device, CapturesAFrameFromTheFirstDevice) {
  const std::vector<DeviceInfo> devices = list_v4l2_devices();
  if (devices.empty()) GTEST_SKIP() << "no V4L2 capture device under /dev/video*";
  CameraOptions o;
  o.name = "device";
  o.driver = DriverKind::kV4l2;
  o.device = devices.front().id;
  o.pixel_format = PixelFormat::kBgr8;
  auto camera = make_v4l2_camera(o);
  Status s = camera->open_and_configure();
  ASSERT_TRUE(s.ok()) << s.error().message;
  ASSERT_TRUE(camera->start().ok());
  // A UVC camera takes up to a few seconds to deliver its first frame.
  Result<Frame> frame = camera->next_frame(5000ms);
  ASSERT_TRUE(frame.ok()) << frame.error().message;
  EXPECT_EQ(frame->width, camera->configuration().width);
  EXPECT_FALSE(frame->image.empty());
}

}  // namespace
}  // namespace omnilux
