// Bayer colour filter arrays for the HDR merge.
//
// Raw frames are merged per CFA site, before demosaicing: each site is one measured
// sample with its own saturation, so the merge weights and the clipped/dark flags stay
// per sample, and the response is applied before any interpolation mixes neighbours
// (demosaicing first would interpolate nonlinear, partly saturated values and blur
// saturation into unsaturated neighbours). It is also a third of the work per frame.
// The linear HDR mosaic is then demosaiced once.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "pipeline/hdr/hdr_options.h"

namespace omnilux {

// The names of the patterns in configs and on the command line: "none", "rg", "gb",
// "gr", "bg" (the colours of the first two pixels of the first row).
const std::vector<std::pair<std::string, CfaPattern>>& cfa_pattern_names();
std::optional<CfaPattern> parse_cfa_pattern(std::string_view name);

// Colour of the site at (y, x): 0 blue, 1 green, 2 red (OpenCV's B, G, R order).
int cfa_colour(CfaPattern pattern, int y, int x);

// Per 2 x 2 block, its B, G (the first green site in raster order) and R samples as one
// pixel of a half-size 3-channel image of the mosaic's depth. Response recovery works
// on this: samples of one colour only, each at a real site.
cv::Mat cfa_half_size_bgr(const cv::Mat& mosaic, CfaPattern pattern);

// Bilinear demosaic of a CV_32FC1 linear mosaic to CV_32FC3 (B, G, R), by normalised
// convolution, so that the borders need no special case.
cv::Mat demosaic_bilinear(const cv::Mat& mosaic, CfaPattern pattern);

}  // namespace omnilux
