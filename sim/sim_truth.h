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
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/exr_io.h"
#include "sim/sim_rig.h"

namespace omnilux {

inline constexpr int kSimTruthVersion = 1;

// truth.json's content.
nlohmann::json sim_truth_json(const SimRig& rig);

struct TruthImage {
  std::string name;  // file name under truth/
  std::string description;
  ExrImage image;
};

// The EXR images of the truth (renders the radiance images not rendered yet).
std::vector<TruthImage> sim_truth_images(const SimRig& rig);

// The response as a table: for v = k / 255, k = 0..255, the normalised signal x with
// response(x) = v (x = 0 at and below the black level).
nlohmann::json response_table(const ResponseOptions& response);

}  // namespace omnilux
