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
// - A recording whose light changes (RecordingManifest::timeline) is played in time:
//   every replay camera of one recording in the process shares one clock, started when
//   the first of them opens (at replay.start_s on the timeline), and one count of the
//   viewport frames streamed. A state timed by at_s begins that long after the start; by
//   at_frame, with the viewport frame of that index. The viewport then streams the
//   state's background frames and the fisheye serves the state's frames (its brackets,
//   and its metering frames at the earlier states' exposures), so a daemon's light
//   meter sees the change and its next bracket is the new light's. The switch is logged
//   at info ("replay DIR: light state 1 from t = 25.0 s").
// Frames report the exposure and gain of the recorded frame they show.
#pragma once

#include <chrono>
#include <filesystem>
#include <memory>
#include <optional>

#include "core/result.h"
#include "drivers/camera.h"

namespace omnilux {

// Builds a replay camera; the recording is read and checked in open().
Result<std::unique_ptr<Camera>> make_replay_camera(const CameraOptions& options);

// When the replay of `recording` (its folder) entered light state `state`; nullopt while
// it has not, or while no replay camera of it lives in this process.
std::optional<std::chrono::steady_clock::time_point> replay_state_since(const std::filesystem::path& recording,
                                                                        int state);
// The light state the replay of `recording` is in; nullopt while no replay camera of it
// lives in this process.
std::optional<int> replay_state(const std::filesystem::path& recording);

}  // namespace omnilux
