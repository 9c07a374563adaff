#include "drivers/builtin_backends.h"

#include "drivers/replay_camera.h"
#include "omnilux/build_config.h"

#if OMNILUX_WITH_ARAVIS
#include "drivers/aravis/aravis_camera.h"
#endif
#if OMNILUX_WITH_LIBCAMERA
#include "drivers/libcamera/libcamera_camera.h"
#endif
#if OMNILUX_WITH_V4L2
#include "drivers/v4l2/v4l2_camera.h"
#endif

namespace omnilux {
namespace {

// A hardware backend this build left out: its listing says why.
[[maybe_unused]] BuiltinBackend not_built(DriverKind kind, std::string why) {
  BuiltinBackend b;
  b.kind = kind;
  b.list = [why = std::move(why)]() -> Result<std::vector<DeviceInfo>> {
    return fail(ErrorCode::kUnsupported, "not built into this omnilux (" + why + ")");
  };
  return b;
}

std::vector<BuiltinBackend> make_table() {
  std::vector<BuiltinBackend> table;
  table.push_back({DriverKind::kReplay, true, make_replay_camera, {}, {}, {}});
#if OMNILUX_WITH_V4L2
  table.push_back({DriverKind::kV4l2, true,
                   [](const CameraOptions& options) -> Result<std::unique_ptr<Camera>> { return make_v4l2_camera(options); },
                   []() -> Result<std::vector<DeviceInfo>> { return list_v4l2_devices(); },
                   "capture device(s) under /dev/video*", {}});
#else
  table.push_back(not_built(DriverKind::kV4l2, "OMNILUX_WITH_V4L2=OFF or linux/videodev2.h missing"));
#endif
#if OMNILUX_WITH_ARAVIS
  table.push_back({DriverKind::kAravis, true,
                   [](const CameraOptions& options) -> Result<std::unique_ptr<Camera>> { return make_aravis_camera(options); },
                   []() -> Result<std::vector<DeviceInfo>> { return list_aravis_devices(); }, "device(s) discovered",
                   query_aravis_device});
#else
  table.push_back(not_built(DriverKind::kAravis, "OMNILUX_WITH_ARAVIS=OFF or libaravis-dev missing"));
#endif
#if OMNILUX_WITH_LIBCAMERA
  table.push_back({DriverKind::kLibcamera, true,
                   [](const CameraOptions& options) -> Result<std::unique_ptr<Camera>> {
                     return make_libcamera_camera(options);
                   },
                   list_libcamera_devices, "camera(s)", {}});
#else
  table.push_back(not_built(DriverKind::kLibcamera, "OMNILUX_WITH_LIBCAMERA=OFF or libcamera-dev missing"));
#endif
  return table;
}

}  // namespace

const std::vector<BuiltinBackend>& builtin_backends() {
  static const std::vector<BuiltinBackend> table = make_table();
  return table;
}

}  // namespace omnilux
