// How the rig takes a fisheye bracket at a capture position: the one a replay recorded,
// the exposures the config lists, or (neither) the bracket planned from metering
// frames before it (pipeline/hdr/bracket_planner.h: hdrgen's rule within the camera's
// exposure range, for the lens's field). The daemon's camera worker, `omnilux record`
// and a simulated recording (sim/sim_bracket.h) take the same one. Runs on the thread
// that owns the camera.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/result.h"
#include "drivers/camera.h"
#include "pipeline/hdr/auto_exposure.h"
#include "pipeline/hdr/bracket_planner.h"

namespace omnilux {

struct TakenBracket {
  std::vector<Frame> frames;        // one per exposure, increasing, tagged as applied
  std::optional<MeteredPlan> plan;  // when it was planned
  std::string source;               // "recorded", "configured" or "planned"
};

// The range a bracket of this camera is planned within: the config's limits where set,
// else the camera's, else 10 µs to 1 s.
ExposureLimits bracket_limits(const CameraOptions& options, const CameraCapabilities& capabilities);

// Puts the camera at `tag` and takes its bracket. `planning`'s limits are replaced by
// bracket_limits(); its hdr and roi are used as they are. Failures name the camera.
Result<TakenBracket> take_bracket(Camera& camera, const std::string& tag, BracketPlanning planning,
                                  const BracketOptions& bracket = {});

// A viewport frame of the board, auto-exposed for it (pipeline/hdr/auto_exposure.h: the
// frame's bright percentile, the board's white, at 80 % of the range through the sRGB
// response), within bracket_limits(), from the stream's exposure. The stream keeps its
// own exposure; the frame carries the one it was taken with. A camera that cannot set
// its exposure (a replay) gives its next frame as it is.
struct AutoExposedFrame {
  Frame frame;
  std::vector<double> tried_us;
  bool converged = false;
};
Result<AutoExposedFrame> take_auto_exposed_frame(Camera& camera, const BracketOptions& bracket = {});

// One line for the log: what was taken, and what the plan could not do.
std::string describe_bracket(const TakenBracket& taken, const std::string& tag);

}  // namespace omnilux
