// Options of response recovery, HDR merge and bracket planning: [hdr] in the config.
#pragma once

#include <string>

#include "core/enum_names.h"
#include "core/problem.h"

namespace omnilux {

// Where the camera response comes from.
enum class ResponseMode {
  kRecover,  // Debevec & Malik 1997 from the bracket itself
  kLinear,   // a linear sensor: only black and saturation levels
  kFile,     // a curve saved earlier (omnilux hdr --save-response)
};

// Weight of a sample in the merge. Both are zero at and below black and at and above
// saturation.
enum class MergeWeight {
  kSnr,  // hat(z) · X(z): for one pixel X ∝ Δt, the inverse variance of shot-noise-limited samples
  kHat,  // hat(z): Debevec & Malik's merge weight
};
inline constexpr EnumNames<MergeWeight, 2> kMergeWeightNames{{{MergeWeight::kSnr, "snr"}, {MergeWeight::kHat, "hat"}}};

// Colour filter array of raw frames, named by the colours of the first two pixels of
// the first row (as the bayer_* pixel formats are). kNone: frames are mono or colour.
enum class CfaPattern { kNone, kRg, kGb, kGr, kBg };

struct HdrOptions {
  ResponseMode response = ResponseMode::kRecover;
  std::string response_file;  // response = "file": a curve JSON
  // Debevec–Malik smoothness weight λ (same meaning as OpenCV's CalibrateDebevec lambda;
  // 50 keeps 200 samples of a noisy 8-bit bracket within 2 % of the true curve, where 10
  // lets noise through and 200 bends the steep ends of gamma curves).
  double lambda = 50;
  // Pixel locations sampled for recovery; raised when too few to determine every level.
  int samples = 200;
  // Significant bits of the samples, LSB-aligned (12-bit data in 16-bit containers:
  // 12); 0: the container's (8 or 16).
  int bit_depth = 0;
  // Digital numbers at and below which a sample is black, and at and above which it is
  // saturated; both get weight zero. saturation_level 0: the largest value of bit_depth.
  double black_level = 0;
  double saturation_level = 0;
  CfaPattern cfa = CfaPattern::kNone;
  MergeWeight merge_weight = MergeWeight::kSnr;
  int threads = 0;  // merge threads; 0: all cores
  // Bracket planning (hdrgen's rule): steps at most max_step_stops apart; the longest
  // exposure puts the darkest pixel of the region at least plan_dark_fraction of the
  // way from black to saturation, the shortest the brightest at most plan_bright_fraction.
  double max_step_stops = 2;
  double plan_dark_fraction = 20.0 / 255.0;
  double plan_bright_fraction = 200.0 / 255.0;
  // The share of the region's samples the rule may leave out at each end: the darkest
  // (holes and black paint, which send little light) stay below the dark level in the
  // longest frame, the brightest (a glint, a few pixels of a bulb) may saturate the
  // shortest. 0: every sample counts, as hdrgen's rule has it.
  double plan_dark_outliers = 0.001;
  double plan_bright_outliers = 1e-5;

  bool operator==(const HdrOptions&) const = default;

  Problems validate() const;
};

}  // namespace omnilux
