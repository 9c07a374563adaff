// The exposures the rig would take the simulated scene at. The fisheye's brackets: the
// scene's fixed exposures when it lists them, else the plan the daemon makes from
// metering frames (pipeline/hdr/bracket_planner.h, BracketPlanning): the merge's default
// options, the sRGB stand-in response, the fisheye's exposure and gain limits, the lens's field
// within the map's θ_max, the first metering at the middle of the limits. The viewport's
// calibration frame: the scene's calibration_exposure_us, else auto-exposed on the
// board (pipeline/hdr/auto_exposure.h) from the live exposure (the middle of the range when
// that is auto too), as the daemon meters it; live frames of an auto viewport
// (exposure_us = 0) are taken at that exposure, locked.
#pragma once

#include <string>
#include <vector>

#include "pipeline/hdr/bracket_planner.h"
#include "pipeline/hdr/hdr_bracket.h"
#include "sim/sim_rig.h"

namespace omnilux {

struct SimBracket {
  std::vector<double> exposures_us;  // increasing
  double gain = 1;                   // every frame's: the scene's, raised by the plan's gain
  bool planned = false;              // false: the scene's exposures_us
  BracketPlan plan;                  // planned only: the plan with its flags
  std::vector<double> metered_us;    // planned only: the metering frames' exposures
};

// Noise indices of metering frames: apart from the bracket's (0, 1, ...).
inline constexpr std::uint64_t kSimMeteringNoiseIndex = 1000;

// Throws omnilux::Error as the planner does (kNotFound for an unknown tag).
SimBracket sim_fisheye_bracket(const SimRig& rig, const std::string& tag);

// The calibration frame's exposure, µs, and how it was found.
struct SimCalibrationExposure {
  double exposure_us = 0;
  bool metered = false;         // false: the scene's calibration_exposure_us
  std::vector<double> tried_us;  // metered only
  bool limited = false;         // metered only: the camera's range stopped it short
};
SimCalibrationExposure sim_calibration_exposure(const SimRig& rig);

// The live frames' exposure, µs: the scene's exposure_us, else (0) the calibration
// frame's auto-exposure, locked for the stream.
double sim_live_exposure_us(const SimRig& rig);

// That bracket's frames at `tag`, 8-bit B, G, R as the merge takes them, named "TAG/k".
std::vector<BracketFrame> sim_bracket_frames(const SimRig& rig, const std::string& tag);

}  // namespace omnilux
