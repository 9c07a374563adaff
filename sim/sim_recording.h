// Renders a whole recording of the simulated rig through the drivers' RecordingWriter:
// the viewport's calibration frame (the board on the table) and background frames, a
// bracket at every fisheye capture position, and the ground truth (sim/sim_truth.h).
//
// Timeline (the recording's clock): the calibration frame at 0; the board is lifted and
// the background frames follow from 2 s at the viewport's frame rate; the fisheye takes
// its bracket at each position in turn, 10 s apart (the time to move it), each exposure
// starting when the previous frame is read out.
#pragma once

#include <filesystem>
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
};

// Writes the recording into `dir` (which must not exist or be empty). Failures of the
// writer come back as the result; rendering throws omnilux::Error as the renderer does.
Result<RecordingManifest> write_sim_recording(const SimRig& rig, const std::filesystem::path& dir,
                                              const SimRecordingOptions& options);

}  // namespace omnilux
