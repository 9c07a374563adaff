#include "pipeline/hdr/bracket_planner.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>

#include "core/error.h"
#include "pipeline/hdr/hdr_bracket.h"
#include "pipeline/hdr/hdr_cfa.h"

namespace omnilux {
namespace {

// What a metering frame says about the region's radiance (X per second), read at the
// ranks the outlier fractions leave out.
struct Range {
  double lo = std::numeric_limits<double>::infinity();  // darkest measured
  double hi = 0;                                        // brightest measured
  bool saturated = false;                               // the bright rank clipped high
  bool black = false;                                   // the dark rank clipped low
  std::size_t samples = 0;
};

// The code at `rank` from the bottom of a histogram.
int code_at_rank(const std::vector<std::size_t>& histogram, std::size_t rank) {
  std::size_t seen = 0;
  for (std::size_t z = 0; z < histogram.size(); ++z) {
    seen += histogram[z];
    if (seen > rank) return static_cast<int>(z);
  }
  return static_cast<int>(histogram.size()) - 1;
}

template <class T>
Range measure(const cv::Mat& frame, double seconds, const ResponseCurve& curve, const HdrOptions& options,
              const cv::Mat& roi) {
  const SensorLevels& lv = curve.levels();
  const int nc = frame.channels();
  const CfaPattern cfa = options.cfa;
  const bool raw = cfa != CfaPattern::kNone;
  const int colours = raw ? 3 : nc;
  const std::size_t bins = std::size_t{1} << (8 * sizeof(T));
  std::vector<std::vector<std::size_t>> histogram(static_cast<std::size_t>(colours), std::vector<std::size_t>(bins, 0));
  for (int y = 0; y < frame.rows; ++y) {
    const T* row = frame.ptr<T>(y);
    const std::uint8_t* inside = roi.empty() ? nullptr : roi.ptr<std::uint8_t>(y);
    for (int x = 0; x < frame.cols; ++x) {
      if (inside != nullptr && inside[x] == 0) continue;
      for (int k = 0; k < nc; ++k) ++histogram[raw ? cfa_colour(cfa, y, x) : k][row[x * nc + k]];
    }
  }
  Range r;
  for (int c = 0; c < colours; ++c) {
    std::size_t n = 0;
    for (std::size_t v : histogram[c]) n += v;
    if (n == 0) continue;
    r.samples += n;
    const auto dark_rank = static_cast<std::size_t>(options.plan_dark_outliers * static_cast<double>(n));
    const auto bright_rank = static_cast<std::size_t>(options.plan_bright_outliers * static_cast<double>(n));
    const int z_dark = code_at_rank(histogram[c], dark_rank);
    const int z_bright = code_at_rank(histogram[c], n - 1 - bright_rank);
    if (z_dark <= lv.black_level) {
      r.black = true;
    } else if (z_dark < lv.saturation_level) {
      r.lo = std::min(r.lo, curve.exposure(c, z_dark) / seconds);
    }
    if (z_bright >= lv.saturation_level) {
      r.saturated = true;
    } else if (z_bright > lv.black_level) {
      r.hi = std::max(r.hi, curve.exposure(c, z_bright) / seconds);
    }
  }
  return r;
}

void check_limits(const ExposureLimits& limits) {
  if (!(limits.min_exposure_us > 0 && limits.min_exposure_us <= limits.max_exposure_us &&
        std::isfinite(limits.max_exposure_us) && limits.max_frames >= 1 && limits.max_gain >= 1 &&
        std::isfinite(limits.max_gain))) {
    throw Error(ErrorCode::kInvalidArgument,
                "exposure limits need 0 < min_exposure_us <= max_exposure_us (finite), max_frames >= 1 and "
                "a finite max_gain >= 1");
  }
}

// The range a metering frame shows, after checking it against the curve and the region.
Range measure_frame(const cv::Mat& metering, double metering_exposure_us, const ResponseCurve& curve,
                    const HdrOptions& options, const cv::Mat& roi) {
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
  const Range r = metering.depth() == CV_8U ? measure<std::uint8_t>(metering, seconds, curve, options, roi)
                                            : measure<std::uint16_t>(metering, seconds, curve, options, roi);
  if (r.samples == 0) throw Error(ErrorCode::kInvalidInput, "the region of interest is empty");
  return r;
}

// The plan from the bright end of the frame at `short_us` and the dark end of the one at
// `long_us` (the same frame for a single metering).
BracketPlan plan_from(const Range& bright, double short_us, const Range& dark, double long_us,
                      const ResponseCurve& curve, const HdrOptions& options, const ExposureLimits& limits) {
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
  double e_hi = bright.hi;
  double e_lo = dark.lo;
  if (bright.saturated) {
    // Brighter than the metering frame can tell: at least X(saturation) / Δt.
    e_hi = std::max(e_hi, x_sat / (short_us * 1e-6)) * headroom;
    plan.short_end_unknown = true;
  }
  if (dark.black) {
    e_lo = std::min(e_lo, x_first / (long_us * 1e-6)) / headroom;
    plan.long_end_unknown = true;
  }
  if (!(e_hi > 0)) e_hi = e_lo;          // only black samples: e_lo is set from the bound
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
  // Past the longest exposure, the gain: one for the whole bracket, as high as the dark
  // end needs and the shortest exposure (at the camera's shortest, divided by it) allows.
  if (longest > limits.max_exposure_us) {
    const double room = std::max(1.0, std::min(limits.max_gain, shortest / limits.min_exposure_us));
    plan.gain = std::min(room, longest / limits.max_exposure_us);
    shortest /= plan.gain;
    longest /= plan.gain;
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

}  // namespace

BracketPlan plan_bracket(const cv::Mat& metering, double metering_exposure_us, const ResponseCurve& curve,
                         const HdrOptions& options, const ExposureLimits& limits, const cv::Mat& roi) {
  check_limits(limits);
  const Range r = measure_frame(metering, metering_exposure_us, curve, options, roi);
  return plan_from(r, metering_exposure_us, r, metering_exposure_us, curve, options, limits);
}

MeteredPlan plan_bracket_metered(const MeterFn& meter, double first_exposure_us, const ResponseCurve& curve,
                                 const HdrOptions& options, const ExposureLimits& limits, const cv::Mat& roi) {
  check_limits(limits);
  if (!(first_exposure_us > 0) || !std::isfinite(first_exposure_us)) {
    throw Error(ErrorCode::kInvalidArgument, "the first metering exposure must be positive and finite");
  }
  std::map<double, Range> metered;  // by applied exposure
  MeteredPlan out;
  const auto take = [&](double exposure_us) {
    const MeteringFrame frame = meter(exposure_us);
    metered[frame.exposure_us] = measure_frame(frame.image, frame.exposure_us, curve, options, roi);
    out.metered_us.push_back(frame.exposure_us);
  };
  take(std::clamp(first_exposure_us, limits.min_exposure_us, limits.max_exposure_us));
  // Exposures this close count as one: a camera rounds what it is asked for.
  constexpr double kSameExposureRel = 1e-3;
  const auto metered_near = [&](double e) {
    return std::any_of(metered.begin(), metered.end(),
                       [&](const auto& m) { return std::abs(m.first - e) <= kSameExposureRel * e; });
  };
  while (true) {
    // The bright end from the shortest frame that measures it (not black there), the
    // dark end from the longest (not saturated there).
    auto bright = std::find_if(metered.begin(), metered.end(),
                               [](const auto& m) { return m.second.hi > 0 || m.second.saturated; });
    if (bright == metered.end()) bright = std::prev(metered.end());
    auto dark = std::find_if(metered.rbegin(), metered.rend(),
                             [](const auto& m) { return std::isfinite(m.second.lo) || m.second.black; });
    if (dark == metered.rend()) dark = metered.rbegin();
    const double short_us = metered.begin()->first, long_us = metered.rbegin()->first;
    out.plan = plan_from(bright->second, bright->first, dark->second, dark->first, curve, options, limits);
    if (static_cast<int>(out.metered_us.size()) >= kMaxMeterings) break;
    // Meter again where the plan does not know its end, unless the camera cannot go
    // further (or that frame was taken already); metering is at the configured gain.
    const double plan_short = out.plan.exposures_us.front() * out.plan.gain;
    const double plan_long = out.plan.exposures_us.back() * out.plan.gain;
    if (out.plan.short_end_unknown && !metered_near(plan_short) && plan_short < short_us) {
      take(plan_short);
    } else if (out.plan.long_end_unknown && !metered_near(plan_long) && plan_long > long_us) {
      take(plan_long);
    } else {
      break;
    }
  }
  return out;
}

ShutterAndGain shutter_and_gain(double exposure_us, const ExposureLimits& limits) {
  if (exposure_us <= limits.max_exposure_us) return {exposure_us, 1};
  return {limits.max_exposure_us, std::min(limits.max_gain, exposure_us / limits.max_exposure_us)};
}

ResponseCurve planning_curve(const HdrOptions& hdr, const cv::Mat& frame) {
  if (frame.empty() || (frame.depth() != CV_8U && frame.depth() != CV_16U)) {
    throw Error(ErrorCode::kInvalidInput, "the metering frame must be a non-empty 8- or 16-bit image");
  }
  const int channels = hdr.cfa != CfaPattern::kNone ? 3 : frame.channels();
  const SensorLevels levels = resolve_levels(hdr, container_bits(frame));
  switch (hdr.response) {
    case ResponseMode::kFile: {
      ResponseCurve curve = load_response(hdr.response_file).value();
      if (curve.channels() != channels) {
        throw Error(ErrorCode::kInvalidInput, hdr.response_file + ": channels: the response has " +
                                                  std::to_string(curve.channels()) + ", the frames " +
                                                  std::to_string(channels));
      }
      return curve;
    }
    case ResponseMode::kLinear: return ResponseCurve::linear(levels, channels);
    case ResponseMode::kRecover: break;
  }
  return ResponseCurve::srgb(levels, channels);
}

MeteredPlan plan_bracket_for(const MeterFn& meter, const BracketPlanning& planning) {
  check_limits(planning.limits);
  const ExposureLimits& l = planning.limits;
  const double first = std::clamp(
      planning.first_exposure_us > 0 ? planning.first_exposure_us : std::sqrt(l.min_exposure_us * l.max_exposure_us),
      l.min_exposure_us, l.max_exposure_us);
  // The first frame tells the curve (depth, channels); the metered plan then takes it
  // as its first metering instead of asking the camera again.
  std::optional<MeteringFrame> first_frame = meter(first);
  const ResponseCurve curve = planning_curve(planning.hdr, first_frame->image);
  const MeterFn metering = [&](double exposure_us) {
    if (first_frame) {
      MeteringFrame f = std::move(*first_frame);
      first_frame.reset();
      return f;
    }
    return meter(exposure_us);
  };
  return plan_bracket_metered(metering, first, curve, planning.hdr, planning.limits, planning.roi);
}

}  // namespace omnilux
