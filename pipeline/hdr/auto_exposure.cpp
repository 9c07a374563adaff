#include "pipeline/hdr/auto_exposure.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "core/error.h"

namespace omnilux {
namespace {

// The sample value at `percentile` of a frame (8- or 16-bit, any channels).
double percentile_value(const cv::Mat& frame, double percentile) {
  if (frame.empty() || (frame.depth() != CV_8U && frame.depth() != CV_16U)) {
    throw Error(ErrorCode::kInvalidInput, "an auto-exposure frame must be a non-empty 8- or 16-bit image");
  }
  const std::size_t bins = frame.depth() == CV_8U ? 256 : 65536;
  std::vector<std::size_t> histogram(bins, 0);
  const cv::Mat flat = frame.reshape(1);
  for (int y = 0; y < flat.rows; ++y) {
    if (frame.depth() == CV_8U) {
      const auto* row = flat.ptr<std::uint8_t>(y);
      for (int x = 0; x < flat.cols; ++x) ++histogram[row[x]];
    } else {
      const auto* row = flat.ptr<std::uint16_t>(y);
      for (int x = 0; x < flat.cols; ++x) ++histogram[row[x]];
    }
  }
  const auto rank = static_cast<std::size_t>(percentile * static_cast<double>(flat.total() - 1));
  std::size_t seen = 0;
  for (std::size_t z = 0; z < bins; ++z) {
    seen += histogram[z];
    if (seen > rank) return static_cast<double>(z);
  }
  return static_cast<double>(bins - 1);
}

}  // namespace

AutoExposure auto_expose(const MeterFn& meter, double first_exposure_us, const ResponseCurve& curve,
                         const ExposureLimits& limits, const AutoExposureOptions& options) {
  if (!(limits.min_exposure_us > 0 && limits.min_exposure_us <= limits.max_exposure_us &&
        std::isfinite(limits.max_exposure_us))) {
    throw Error(ErrorCode::kInvalidArgument, "auto-exposure: limits need 0 < min_exposure_us <= max_exposure_us");
  }
  if (!(options.bright_percentile > 0 && options.bright_percentile < 1) ||
      !(options.target_fraction > 0 && options.target_fraction < 1) || !(options.tolerance_stops > 0) ||
      options.max_frames < 1) {
    throw Error(ErrorCode::kInvalidArgument, "auto-exposure: options out of range");
  }
  if (!(first_exposure_us > 0) || !std::isfinite(first_exposure_us)) {
    throw Error(ErrorCode::kInvalidArgument, "auto-exposure: the first exposure must be positive and finite");
  }
  const SensorLevels& lv = curve.levels();
  const double target = lv.black_level + options.target_fraction * (lv.saturation_level - lv.black_level);
  const double x_target = curve.exposure(0, target);
  // A clipped frame says only that the light is brighter: two stops down at least.
  constexpr double kClippedStepStops = 2;
  AutoExposure out;
  double exposure = std::clamp(first_exposure_us, limits.min_exposure_us, limits.max_exposure_us);
  for (int k = 0; k < options.max_frames; ++k) {
    const MeteringFrame frame = meter(exposure);
    const double applied = frame.exposure_us > 0 ? frame.exposure_us : exposure;
    out.tried_us.push_back(applied);
    out.exposure_us = applied;
    const double z = percentile_value(frame.image, options.bright_percentile);
    double next = applied;
    if (z >= lv.saturation_level) {
      next = applied * std::exp2(-kClippedStepStops);
    } else if (z <= lv.black_level) {
      next = applied * std::exp2(kClippedStepStops);
    } else {
      const double step = x_target / curve.exposure(0, z);
      if (std::abs(std::log2(step)) <= options.tolerance_stops) {
        out.converged = true;
        return out;
      }
      next = applied * step;
    }
    const double clamped = std::clamp(next, limits.min_exposure_us, limits.max_exposure_us);
    if (clamped != next && std::abs(clamped - applied) <= 1e-9 * applied) {
      out.limited = true;  // the camera cannot go further that way
      return out;
    }
    exposure = clamped;
  }
  return out;
}

}  // namespace omnilux
