// The replay backend: serves a recording (drivers/recording.h) through the Camera
// interface, so everything downstream runs without a rig. CameraOptions::device is the
// recording folder and CameraOptions::name the recorded camera to serve.
//
// - A viewport camera streams its recorded viewport frames in order, at the recorded
//   rate (replay.paced) or as fast as they are asked for (no frame is dropped then),
//   once or in a loop (replay.loop); the end of a recording that does not loop ends
//   the stream (kDisconnected, "the recording ended").
// - A fisheye camera streams the bracket frame of its current position at its current
//   exposure: set_exposure() picks a recorded exposure (an exposure that is not in the
//   recording is refused with the list of those that are), select_position() picks C1
//   or C2, and capture_bracket() therefore returns the recorded bracket.
// - Faults (CameraOptions::faults) are injected as described there; a disconnect lasts
//   until the camera is closed and opened again.
// Frames report the exposure and gain of the recorded frame they show.
#pragma once

#include <memory>

#include "core/result.h"
#include "drivers/camera.h"

namespace omnilux {

// Builds a replay camera; the recording is read and checked in open().
Result<std::unique_ptr<Camera>> make_replay_camera(const CameraOptions& options);

}  // namespace omnilux
