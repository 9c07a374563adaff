// The V4L2 backend: UVC cameras and capture cards through mmap streaming. Exposure is
// manual (V4L2_CID_EXPOSURE_AUTO = manual, V4L2_CID_EXPOSURE_ABSOLUTE in 100 µs units);
// gain maps onto V4L2_CID_GAIN with the control's default as unity. V4L2 has no per-frame
// exposure metadata, so each frame is tagged from the time the exposure was set: frames
// that ended before the change carry the old value, and so do the frame in progress and
// the next `exposure_latency_frames` (the sensor's pipeline); the bracket logic of Camera
// discards them.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/result.h"
#include "drivers/camera.h"
#include "drivers/camera_options.h"
#include "drivers/device_info.h"
#include "drivers/v4l2/device_io.h"

namespace omnilux {

struct V4l2Options {
  int buffer_count = 4;             // mmap buffers requested; the driver may grant fewer (>= 2)
  int exposure_latency_frames = 2;  // frames started after a change still exposed with the old value
  int poll_slice_ms = 100;          // the acquisition thread checks for stop this often

  bool operator==(const V4l2Options&) const = default;
  Problems validate() const;
};

// Devices under /dev/video* that can capture (metadata nodes are skipped): id is the node,
// model the card, driver the kernel driver, bus the bus info, formats the fourccs the
// device lists; gain is relative to the control's default.
std::vector<DeviceInfo> list_v4l2_devices(V4l2DeviceIo& io = *system_v4l2_io());
// One device; fails when it cannot be opened or does not capture video.
Result<DeviceInfo> query_v4l2_device(V4l2DeviceIo& io, const std::string& path);

// An unopened V4L2 camera. `options.device` is the node ("/dev/video0"); empty opens the
// first capture device found.
std::unique_ptr<Camera> make_v4l2_camera(const CameraOptions& options, const V4l2Options& v4l2 = {},
                                         std::shared_ptr<V4l2DeviceIo> io = system_v4l2_io());

}  // namespace omnilux
