// The HDR merge: a weighted mean, in the linear radiance domain, of every frame's
// relative exposure X(z) / Δt (Debevec & Malik, Eq. 6), weighted by the hat times X(z)
// by default (MergeWeight::kSnr: longer exposures of a pixel have more signal, so less
// relative shot noise), or by the hat alone.
//
// One fused pass per row over all frames with lookup tables (weight and weight·X per
// level and channel), blocks of samples summed together in SSE registers, then the
// quotients four at a time: no temporary image per frame; rows are split over threads.
// Samples at or below black and at or above saturation have weight zero. A channel with
// no weighted sample gets a defined value and a flag: saturated in the shortest frame
// -> the shortest frame's value (a lower bound) and kHdrClipped; otherwise (black in the
// longest frame) -> the longest frame's value and kHdrDark. The result is always finite
// and non-negative.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "pipeline/hdr/hdr_bracket.h"
#include "pipeline/hdr/hdr_options.h"
#include "pipeline/hdr/response_curve.h"

namespace omnilux {

// Bits of HdrImage::mask. 0: every channel of the pixel has a well-exposed sample.
enum HdrFlag : std::uint8_t {
  kHdrClipped = 1,  // some channel is saturated in every frame
  kHdrDark = 2,     // some channel is black in every frame
};

struct HdrImage {
  cv::Mat radiance;  // CV_32FC3, B, G, R: relative radiance (X per second), finite, >= 0
  cv::Mat mask;      // CV_8UC1: HdrFlag bits
  std::size_t clipped_pixels = 0;
  std::size_t dark_pixels = 0;
};

class HdrMerger {
 public:
  // Uses options.cfa, options.merge_weight and options.threads. The curve's channels must match the frames
  // (3 for colour or CFA frames, 1 for mono frames).
  HdrMerger(ResponseCurve curve, const HdrOptions& options);

  // Frames in any order; throws Error(kInvalidInput) on a bad bracket (see
  // sorted_bracket) or frames the curve does not fit. Mono frames give grey radiance.
  HdrImage merge(const std::vector<BracketFrame>& frames) const;

  const ResponseCurve& curve() const { return curve_; }

 private:
  ResponseCurve curve_;
  CfaPattern cfa_;
  int threads_;
  int levels_;                // table entries per channel: 2^bit_depth + 1
  std::vector<float> table_;  // [channel][z]: weight, weight · X(z); the last z stands for values beyond bit_depth
  std::vector<float> exposure_;  // [channel][z]: X(z), for the flagged fallback
};

// One-shot form.
HdrImage merge_bracket(const std::vector<BracketFrame>& frames, const ResponseCurve& curve,
                       const HdrOptions& options);

}  // namespace omnilux
