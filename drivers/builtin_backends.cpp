#include "drivers/builtin_backends.h"

#include "omnilux/build_config.h"

namespace omnilux {

std::vector<std::pair<DriverKind, CameraFactory>> builtin_backends() {
  std::vector<std::pair<DriverKind, CameraFactory>> backends;
  // One entry per backend compiled into drivers/, guarded by its OMNILUX_WITH_* switch.
  return backends;
}

}  // namespace omnilux
