// The ground truth of a simulated recording, as the files under truth/ hold it:
//
//   truth.json                 cameras (models, poses, sensors, responses), emitters and
//                              their corners, the board's features, the table, the room
//   viewport_background.exr    true radiance of the viewport's background frames
//   viewport_calibration.exr   ... of its calibration frame (the board on the table)
//   fisheye_C1.exr, _C2.exr    true radiance of each fisheye capture before the lens, the
//                              response and the noise; plane "lens_factor": the lens's
//                              relative response (falloff × vignetting), so the sensor's
//                              signal is radiance × lens_factor × exposure × gain × sensitivity
//   table_irradiance.exr       irradiance E on the table top (z = 0), row 0 at max y
//   states/<i>/…               a scene whose light changes: the same (but the calibration
//                              image) under light state i >= 1 (sim/sim_recording.h)
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/exr_io.h"
#include "sim/sim_rig.h"

namespace omnilux {

inline constexpr int kSimTruthVersion = 1;

// truth.json's content. A later light state's (sim/sim_recording.h) gives the live
// exposure of the recording, locked in its first state, and names no calibration image.
nlohmann::json sim_truth_json(const SimRig& rig, std::optional<double> state_live_exposure_us = std::nullopt);

struct TruthImage {
  std::string name;  // file name under truth/
  std::string description;
  ExrImage image;
};

// The EXR images of the truth (renders the radiance images not rendered yet); without
// the calibration frame's when `calibration` is false.
std::vector<TruthImage> sim_truth_images(const SimRig& rig, bool calibration = true);

// The response as a table: for v = k / 255, k = 0..255, the normalised signal x with
// response(x) = v (x = 0 at and below the black level).
nlohmann::json response_table(const ResponseOptions& response);

}  // namespace omnilux
