// Auto-exposure for one frame that must not clip: the viewport's calibration frame,
// whose board white the photometric link reads (a saturated white says only that the
// light is brighter). The exposure that puts the frame's bright percentile at a target
// level, found by metering frames and refining (the response tells how far a level is
// from the target), within the camera's range; then locked.
#pragma once

#include <vector>

#include "pipeline/hdr/bracket_planner.h"
#include "pipeline/hdr/response_curve.h"

namespace omnilux {

struct AutoExposureOptions {
  // The share of the samples at and above which the frame is read: the board's white
  // (a sixth of the lab's frame) is brighter than the rest of a table scene.
  double bright_percentile = 0.99;
  // The level that percentile is put at, of the range: below saturation with room for
  // the brightest white and noise.
  double target_fraction = 0.8;
  // Close enough: within this many stops of the target.
  double tolerance_stops = 0.15;
  int max_frames = 6;
};

struct AutoExposure {
  double exposure_us = 0;       // the exposure locked
  std::vector<double> tried_us;  // every metering frame's, in order (the last is the locked one)
  bool converged = false;        // the last frame's percentile is within tolerance of the target
  bool limited = false;          // the camera's range stopped it short of the target
};

// Meters at `first_exposure_us` (clamped to `limits`) and refines. Throws omnilux::Error
// (kInvalidArgument) on bad limits or options, and what `meter` throws.
AutoExposure auto_expose(const MeterFn& meter, double first_exposure_us, const ResponseCurve& curve,
                         const ExposureLimits& limits, const AutoExposureOptions& options = {});

}  // namespace omnilux
