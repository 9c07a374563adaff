#include "drivers/builtin_backends.h"

#include "drivers/replay_camera.h"
#include "omnilux/build_config.h"

namespace omnilux {

std::vector<std::pair<DriverKind, CameraFactory>> builtin_backends() {
  std::vector<std::pair<DriverKind, CameraFactory>> backends;
  // One entry per backend compiled into drivers/; hardware backends guarded by their
  // OMNILUX_WITH_* switch.
  backends.emplace_back(DriverKind::kReplay, make_replay_camera);
  return backends;
}

}  // namespace omnilux
