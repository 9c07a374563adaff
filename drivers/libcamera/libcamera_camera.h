// The libcamera backend: embedded sensors (Raspberry Pi, i.MX, Rockchip, IPU3 ...).
// Auto exposure is off (AeEnable = false) and every request carries its own ExposureTime
// and AnalogueGain; each completed request's metadata ExposureTime and AnalogueGain tag
// its frame, so the bracket logic of Camera keeps exactly the frames the sensor took with
// the exposure asked for, however many frames its pipeline delays a control.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/problem.h"
#include "core/result.h"
#include "drivers/camera.h"
#include "drivers/camera_options.h"
#include "drivers/device_info.h"

namespace omnilux {

struct LibcameraOptions {
  // Requests in flight. Each one queued ahead of a change still carries the old
  // exposure, so fewer is faster to bracket and more is safer against frame drops.
  int buffer_count = 3;

  bool operator==(const LibcameraOptions&) const = default;
  Problems validate() const;
};

// Starts libcamera's camera manager (one per process, shared) and lists its cameras: id,
// model, the formats of the raw stream by libcamera name, exposure and analogue gain.
Result<std::vector<DeviceInfo>> list_libcamera_devices();

// An unopened libcamera camera; `options.device` is a libcamera camera id (empty: the
// first camera).
std::unique_ptr<Camera> make_libcamera_camera(const CameraOptions& options, const LibcameraOptions& libcamera = {});

}  // namespace omnilux
