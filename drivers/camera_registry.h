// The backend registry: how a [[cameras]] entry becomes a Camera without drivers/ knowing
// every backend. It starts with the backends of drivers/builtin_backends.h that were built
// in (replay, and V4L2, Aravis, libcamera as configured). The `sim` backend lives above
// drivers/: sim/ registers it in register_sim_backend() (sim/sim_backend.h), which cli/
// calls before any subcommand runs and tests call themselves. After libcamera's
// PipelineHandlerFactory, but with an explicit call instead of static constructors, which
// static libraries would drop.
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include "core/result.h"
#include "drivers/camera.h"
#include "drivers/camera_options.h"

namespace omnilux {

// Builds an unopened camera from validated options. Called on the caller's thread.
using CameraFactory = std::function<Result<std::unique_ptr<Camera>>(const CameraOptions&)>;

// Registers the backend of `kind`, replacing any earlier one, and returns the one it
// replaced (empty if none), so tests can put it back. Thread-safe.
CameraFactory register_backend(DriverKind kind, CameraFactory factory);

// The kinds that make_camera() can build now.
std::vector<DriverKind> registered_backends();

// Validates the options and builds the camera with its backend's factory: kInvalidArgument
// for invalid options, kUnsupported for a backend not built into or registered with
// this binary. The camera is returned closed: call open_and_configure().
Result<std::unique_ptr<Camera>> make_camera(const CameraOptions& options);

}  // namespace omnilux
