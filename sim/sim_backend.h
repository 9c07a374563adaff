// Registers the `sim` camera backend (sim/sim_camera.h) with the driver registry: a
// [[cameras]] entry with driver = "sim" renders its device's scene file live (empty
// device: the built-in lab).
#pragma once

#include <filesystem>

namespace omnilux {

// Idempotent; call before the first make_camera(). Relative scene paths are resolved
// against the working directory: the daemon resolves a config's paths against the
// config file's folder first (resolve_config_path).
void register_sim_backend();

}  // namespace omnilux
