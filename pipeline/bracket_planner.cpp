#include "pipeline/bracket_planner.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "core/error.h"
#include "pipeline/hdr_cfa.h"

namespace omnilux {
namespace {

// What the metering frame says about the region's radiance (X per second).
struct Range {
  double lo = std::numeric_limits<double>::infinity();  // darkest measured
  double hi = 0;                                        // brightest measured
  bool saturated = false;                               // some sample clipped high
  bool black = false;                                   // some sample clipped low
  std::size_t samples = 0;
};

template <class T>
Range measure(const cv::Mat& frame, double seconds, const ResponseCurve& curve, CfaPattern cfa, const cv::Mat& roi) {
  const SensorLevels& lv = curve.levels();
  const int nc = frame.channels();
  const bool raw = cfa != CfaPattern::kNone;
  Range r;
  for (int y = 0; y < frame.rows; ++y) {
    const T* row = frame.ptr<T>(y);
    const std::uint8_t* inside = roi.empty() ? nullptr : roi.ptr<std::uint8_t>(y);
    for (int x = 0; x < frame.cols; ++x) {
      if (inside != nullptr && inside[x] == 0) continue;
      for (int k = 0; k < nc; ++k) {
        const double z = row[x * nc + k];
        const int channel = raw ? cfa_colour(cfa, y, x) : k;
        ++r.samples;
        if (z >= lv.saturation_level) {
          r.saturated = true;
        } else if (z <= lv.black_level) {
          r.black = true;
        } else {
          const double e = curve.exposure(channel, z) / seconds;
          r.lo = std::min(r.lo, e);
          r.hi = std::max(r.hi, e);
        }
      }
    }
  }
  return r;
}

}  // namespace

BracketPlan plan_bracket(const cv::Mat& metering, double metering_exposure_us, const ResponseCurve& curve,
                         const HdrOptions& options, const ExposureLimits& limits, const cv::Mat& roi) {
  if (!(limits.min_exposure_us > 0 && limits.min_exposure_us <= limits.max_exposure_us &&
        std::isfinite(limits.max_exposure_us) && limits.max_frames >= 1)) {
    throw Error(ErrorCode::kInvalidArgument,
                "exposure limits need 0 < min_exposure_us <= max_exposure_us (finite) and max_frames >= 1");
  }
  if (!(metering_exposure_us > 0) || !std::isfinite(metering_exposure_us)) {
    throw Error(ErrorCode::kInvalidInput, "the metering exposure must be positive and finite");
  }
  if (metering.empty() || (metering.depth() != CV_8U && metering.depth() != CV_16U)) {
    throw Error(ErrorCode::kInvalidInput, "the metering frame must be a non-empty 8- or 16-bit image");
  }
  const bool raw = options.cfa != CfaPattern::kNone;
  const int needed = raw ? 3 : metering.channels();
  if ((raw && metering.channels() != 1) || curve.channels() != needed) {
    throw Error(ErrorCode::kInvalidInput, "the response has " + std::to_string(curve.channels()) +
                                              " channels; the metering frame needs " + std::to_string(needed));
  }
  if (!roi.empty() && (roi.type() != CV_8UC1 || roi.size() != metering.size())) {
    throw Error(ErrorCode::kInvalidInput, "the region of interest must be CV_8UC1 of the frame's size");
  }
  const double seconds = metering_exposure_us * 1e-6;
  const Range r = metering.depth() == CV_8U ? measure<std::uint8_t>(metering, seconds, curve, options.cfa, roi)
                                            : measure<std::uint16_t>(metering, seconds, curve, options.cfa, roi);
  if (r.samples == 0) throw Error(ErrorCode::kInvalidInput, "the region of interest is empty");

  const SensorLevels& lv = curve.levels();
  const double span = lv.saturation_level - lv.black_level;
  // Channel 0 stands for all: the targets are levels, and every channel's X is anchored
  // at mid-range alike; the per-channel radiance already went through its own curve.
  const double x_dark = curve.exposure(0, lv.black_level + options.plan_dark_fraction * span);
  const double x_bright = curve.exposure(0, lv.black_level + options.plan_bright_fraction * span);
  const double x_sat = curve.exposure(0, lv.saturation_level);
  const double x_first = curve.exposure(0, std::min(lv.black_level + 1, lv.saturation_level));
  const double headroom = std::exp2(options.max_step_stops);

  BracketPlan plan;
  double e_hi = r.hi;
  double e_lo = r.lo;
  if (r.saturated) {
    // Brighter than the metering frame can tell: at least X(saturation) / Δt.
    e_hi = std::max(e_hi, x_sat / seconds) * headroom;
    plan.short_end_unknown = true;
  }
  if (r.black) {
    e_lo = std::min(e_lo, x_first / seconds) / headroom;
    plan.long_end_unknown = true;
  }
  if (!(e_hi > 0)) e_hi = e_lo;  // only black samples: e_lo is set from the bound
  if (!std::isfinite(e_lo)) e_lo = e_hi;  // only saturated samples

  double shortest = x_bright / e_hi * 1e6;
  double longest = x_dark / e_lo * 1e6;
  if (longest < shortest) {
    // One frame can hold the whole region: any exposure between the two does.
    shortest = longest = std::sqrt(shortest * longest);
  }
  if (shortest < limits.min_exposure_us) {
    plan.short_end_limited = true;
    shortest = limits.min_exposure_us;
  }
  if (longest > limits.max_exposure_us) {
    plan.long_end_limited = true;
    longest = limits.max_exposure_us;
  }
  shortest = std::clamp(shortest, limits.min_exposure_us, limits.max_exposure_us);
  longest = std::clamp(longest, shortest, limits.max_exposure_us);

  const double stops = std::log2(longest / shortest);
  int frames = stops > 0 ? static_cast<int>(std::ceil(stops / options.max_step_stops - 1e-9)) + 1 : 1;
  if (frames > limits.max_frames) {
    plan.frames_limited = true;
    frames = limits.max_frames;
  }
  for (int k = 0; k < frames; ++k) {
    plan.exposures_us.push_back(frames == 1 ? shortest : shortest * std::pow(longest / shortest, double(k) / (frames - 1)));
  }
  return plan;
}

}  // namespace omnilux
