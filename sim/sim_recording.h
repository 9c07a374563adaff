// Renders a whole recording of the simulated rig through the drivers' RecordingWriter:
// the viewport's calibration frame (the board on the table) and background frames, a
// bracket at every fisheye capture position, and the ground truth (sim/sim_truth.h).
//
// Timeline (the recording's clock): the calibration frame at 0; the board is lifted and
// the background frames follow from 2 s at the viewport's frame rate; the fisheye takes
// its bracket at each position in turn, 10 s apart (the time to move it), each exposure
// starting when the previous frame is read out.
//
// A scene whose light changes (SceneOptions::events) is recorded in every state of its
// light (sim/scene_options.h, scene_states): the first as above; each later one, after
// the previous on the recording's clock, repeats the background frames (at the live
// exposure of the first) and the brackets, planned under its light, with metering
// frames at the earlier states' bracket exposures; and its truth under
// truth/states/<i>/ (truth.json, and the EXR images but viewport_calibration.exr).
// The manifest's timeline says which frames are whose.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/result.h"
#include "drivers/recording.h"
#include "sim/sim_rig.h"

namespace omnilux {

struct TruthBytes {
  std::string name;  // under truth/
  std::string bytes;
  std::string description;
};

struct SimRecordingOptions {
  int frames = 0;  // background viewport frames; 0: the scene's `frames`
  std::string created_by = "omnilux sim";
  nlohmann::json source = nlohmann::json::object();  // scene file, seed: kept in the manifest
  std::vector<TruthBytes> extra_truth;               // e.g. the scene file as read
  // A scene as TOML (sim/scene_loader.h's scene_to_toml): set, a recording of a scene
  // whose light changes keeps each state's static scene as its truth,
  // truth/states/<i>/scene.toml (drivers/recording.h, state_scene_file()).
  std::function<std::string(const SceneOptions&)> scene_toml;
};

// Writes the recording into `dir` (which must not exist or be empty). Failures of the
// writer come back as the result; rendering throws omnilux::Error as the renderer does.
Result<RecordingManifest> write_sim_recording(const SimRig& rig, const std::filesystem::path& dir,
                                              const SimRecordingOptions& options);

}  // namespace omnilux
