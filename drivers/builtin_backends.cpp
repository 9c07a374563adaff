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

std::vector<std::pair<DriverKind, CameraFactory>> builtin_backends() {
  std::vector<std::pair<DriverKind, CameraFactory>> backends;
  // One entry per backend compiled into drivers/; hardware backends guarded by their
  // OMNILUX_WITH_* switch.
  backends.emplace_back(DriverKind::kReplay, make_replay_camera);
#if OMNILUX_WITH_ARAVIS
  backends.emplace_back(DriverKind::kAravis, [](const CameraOptions& options) -> Result<std::unique_ptr<Camera>> {
    return make_aravis_camera(options);
  });
#endif
#if OMNILUX_WITH_LIBCAMERA
  backends.emplace_back(DriverKind::kLibcamera, [](const CameraOptions& options) -> Result<std::unique_ptr<Camera>> {
    return make_libcamera_camera(options);
  });
#endif
#if OMNILUX_WITH_V4L2
  backends.emplace_back(DriverKind::kV4l2, [](const CameraOptions& options) -> Result<std::unique_ptr<Camera>> {
    return make_v4l2_camera(options);
  });
#endif
  return backends;
}

}  // namespace omnilux
