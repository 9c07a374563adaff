// How far a composite is from the truth composite of the same viewport frame (the same
// frame composited with the layers of the true light: sim/truth_lighting.h):
//
//   psnr_object_db    PSNR of the composites over the object mask: the pixels that
//                     either set of layers covers (coverage > 0), every channel
//   psnr_shadow_db    PSNR of the composites over the shadow region: the pixels neither
//                     covers whose true shadow ratio is below 1 - shadow_epsilon in some
//                     channel (the table pixels the true shadow darkens)
//   shadow_ratio_mae  mean absolute difference of the shadow ratios, over the channels of
//                     the pixels neither covers where either ratio is below
//                     1 - shadow_epsilon (a missing shadow and a spurious one both count)
//
// PSNR = 10 log10(peak² / MSE) with peak 255 for 8-bit composites (CV_8UC3) and 1 for
// linear ones (CV_32FC3): +inf when the composites agree over the region, NaN when the
// region is empty. The layers must be of the composites' size.
#pragma once

#include <cstddef>

#include <opencv2/core.hpp>

#include "render/layers.h"

namespace omnilux {

// A shadow darker than 1 - 0.02: below the spec's shadow-ratio tolerance (0.02) a
// darkening is not told from none, so it does not make a pixel part of the region.
inline constexpr double kShadowRegionEpsilon = 0.02;

struct CompositeMetrics {
  double psnr_object_db = 0;
  double psnr_shadow_db = 0;
  double shadow_ratio_mae = 0;
  std::size_t object_pixels = 0;
  std::size_t shadow_pixels = 0;  // the region of psnr_shadow_db
  std::size_t ratio_pixels = 0;   // the region of shadow_ratio_mae
};

// Throws omnilux::Error (kInvalidArgument) when the types or sizes disagree.
CompositeMetrics compare_composites(const Layers& truth_layers, const cv::Mat& truth_composite,
                                    const Layers& tested_layers, const cv::Mat& tested_composite,
                                    double shadow_epsilon = kShadowRegionEpsilon);

// The peak value of a composite's pixels: 255 for CV_8UC3, 1 for CV_32FC3; throws
// omnilux::Error (kInvalidArgument) for another type.
double composite_peak(const cv::Mat& composite);

// PSNR over the pixels of `mask` (CV_8UC1, non-zero: in): `peak` as above.
double masked_psnr_db(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask, double peak);

}  // namespace omnilux
