// The backends that live in drivers/; the registry starts with them.
#pragma once

#include <utility>
#include <vector>

#include "drivers/camera_registry.h"

namespace omnilux {

std::vector<std::pair<DriverKind, CameraFactory>> builtin_backends();

}  // namespace omnilux
