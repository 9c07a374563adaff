// The backends that live in drivers/, each once: the registry starts with those built in,
// and `omnilux cameras` lists the devices of those that have devices to list.
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "core/result.h"
#include "drivers/camera_options.h"
#include "drivers/camera_registry.h"
#include "drivers/device_info.h"

namespace omnilux {

struct BuiltinBackend {
  DriverKind kind = DriverKind::kReplay;
  bool built = false;  // compiled into this omnilux (its OMNILUX_WITH_* switch and libraries)
  CameraFactory make;  // empty when not built
  // The devices it sees; empty for a backend without devices (replay). When not built it
  // fails, saying what the build lacked.
  std::function<Result<std::vector<DeviceInfo>>()> list;
  std::string_view listed;  // what list() looks through: "capture device(s) under /dev/video*"
  // One device by id, without discovery; empty when the backend only lists (or is not built).
  std::function<Result<DeviceInfo>(const std::string& id)> query;
};

// In the order `omnilux cameras` shows them.
const std::vector<BuiltinBackend>& builtin_backends();

}  // namespace omnilux
