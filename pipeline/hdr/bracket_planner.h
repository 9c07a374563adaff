// Bracket planning from one metering frame (hdrgen's rule): exposures at most
// max_step_stops apart such that the longest has no black pixel in the region of
// interest and the shortest no saturated one, within the camera's limits.
//
// "No black pixel" means the darkest pixel reaches plan_dark_fraction of the way from
// black to saturation, "no saturated one" that the brightest stays below
// plan_bright_fraction (Ward's hdrgen advice: about 20 and 200 of 255), leaving out
// plan_dark_outliers and plan_bright_outliers of the samples at each end. A metering
// frame only bounds what it clips: saturated (or black) pixels give a lower (upper)
// bound on radiance, the plan extends max_step_stops past it and says that end is
// unknown, so the caller meters again at that exposure and plans again:
// plan_bracket_metered does so.
#pragma once

#include <functional>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "pipeline/hdr/hdr_options.h"
#include "pipeline/hdr/response_curve.h"

namespace omnilux {

struct ExposureLimits {
  double min_exposure_us = 10;
  double max_exposure_us = 1e6;
  int max_frames = 16;
  // How far the analogue gain may be raised above the camera's configured one when the
  // longest exposure still leaves the region black (1: never). The gain lifts a dim
  // room's signal above the read noise and the quantisation, which a longer exposure
  // can no longer do; photons, and so shot noise, stay as they are.
  double max_gain = 1;

  bool operator==(const ExposureLimits&) const = default;
};

struct BracketPlan {
  std::vector<double> exposures_us;  // increasing, each taken at `gain`
  // The gain every frame of the bracket is taken at, over the configured one (1 up to
  // limits.max_gain): raised when the longest exposure would exceed max_exposure_us, as
  // far as the shortest exposure allows (one gain for the bracket, so that its frames
  // differ only in their exposure).
  double gain = 1;
  bool short_end_unknown = false;    // the metering frame saturates in the region: meter again at the shortest
  bool long_end_unknown = false;     // the metering frame is black in the region: meter again at the longest
  bool short_end_limited = false;    // the camera's shortest exposure still saturates the brightest pixel
  bool long_end_limited = false;     // the camera's longest exposure still leaves the darkest pixel black
  bool frames_limited = false;       // max_frames forced steps wider than max_step_stops
};

// `metering`: a frame as the merge takes it (8/16-bit, mono, colour, or a CFA mosaic with
// options.cfa) taken with `metering_exposure_us`; `roi`: CV_8UC1, non-zero inside, or
// empty for the whole frame. Uses options.max_step_stops, plan_dark_fraction,
// plan_bright_fraction and cfa. Throws Error(kInvalidInput) on a frame the curve does
// not fit, an empty region, or a non-positive exposure; kInvalidArgument on bad limits.
BracketPlan plan_bracket(const cv::Mat& metering, double metering_exposure_us, const ResponseCurve& curve,
                         const HdrOptions& options, const ExposureLimits& limits, const cv::Mat& roi = cv::Mat());

// A metering frame as the merge takes it, and the exposure the camera applied, times the
// gain it applied over the configured one.
struct MeteringFrame {
  cv::Mat image;
  double exposure_us = 0;
};
// Takes a metering frame at (about) the exposure asked for, µs at the configured gain:
// beyond limits.max_exposure_us, at max_exposure_us with the gain raised by the rest
// (shutter_and_gain); throws to abandon the plan.
using MeterFn = std::function<MeteringFrame(double exposure_us)>;

// An exposure at the configured gain as the camera takes it: the shutter alone up to
// max_exposure_us, beyond it max_exposure_us with the gain raised by the rest (at most
// limits.max_gain).
struct ShutterAndGain {
  double exposure_us = 0;
  double gain = 1;  // over the configured one
};
ShutterAndGain shutter_and_gain(double exposure_us, const ExposureLimits& limits);

struct MeteredPlan {
  BracketPlan plan;
  std::vector<double> metered_us;  // the exposures metered, in order
};

// At most this many metering frames per plan: from the middle of a 1e5 range, an end
// that clips needs three or four to be found.
inline constexpr int kMaxMeterings = 8;

// The plan from as many metering frames as it takes: meters at `first_exposure_us`
// (clamped to the limits), then again at the plan's shortest exposure while the
// shortest metered frame saturates the region, and at its longest while the longest is
// black, until both ends are known, the camera's limit is reached, or kMaxMeterings
// frames were taken. The bright end is read from the shortest frame, the dark end from
// the longest. Throws as plan_bracket does, and what `meter` throws.
MeteredPlan plan_bracket_metered(const MeterFn& meter, double first_exposure_us, const ResponseCurve& curve,
                                 const HdrOptions& options, const ExposureLimits& limits,
                                 const cv::Mat& roi = cv::Mat());

// How the rig plans a fisheye bracket: the daemon's rule, which a simulated recording
// follows too, so that a replay holds the bracket the rig would have taken.
struct BracketPlanning {
  HdrOptions hdr;                // [hdr]: the rule's levels, fractions and outliers, the response's source
  ExposureLimits limits;         // the camera's
  cv::Mat roi;                   // the lens's field (CV_8UC1, non-zero inside); empty: the whole frame
  double first_exposure_us = 0;  // where metering starts; 0: the geometric middle of the limits
};

// The response a bracket is planned with before one is recovered from it, for frames
// like `frame` (its depth and channels; a CFA mosaic has three): hdr's response file,
// the linear levels, or (to be recovered) the sRGB stand-in. Throws omnilux::Error
// naming the file when the response file cannot be read or does not fit.
ResponseCurve planning_curve(const HdrOptions& hdr, const cv::Mat& frame);

// plan_bracket_metered from the first metering exposure `planning` gives, with the
// planning curve of that first frame.
MeteredPlan plan_bracket_for(const MeterFn& meter, const BracketPlanning& planning);

}  // namespace omnilux
