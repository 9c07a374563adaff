// From the simulated sensor's codes to a frame's native layout (drivers/pixel_format.h):
// RGB or BGR order, a Bayer mosaic, a mono sensor, or YUYV.
//
// A mono sensor sees the Rec. 709 luminance of the radiance; the colour formats see
// R, G and B. The sensor quantises to the format's depth when that is less than its own
// (an 8-bit stream of a 12-bit sensor); 16-bit formats hold the codes MSB-aligned, so
// full scale is 65535 (a 12-bit code c is stored as c · 16).
#pragma once

#include <opencv2/core/mat.hpp>

#include "drivers/pixel_format.h"

namespace omnilux {

// Bits the codes of a frame in `format` have: min(sensor bits, the format's bits).
int effective_bit_depth(int sensor_bits, PixelFormat format);

// Whether a sensor of `sensor_bits` can deliver `format`: 16-bit formats need a sensor
// deeper than 8 bits.
bool sensor_supports(int sensor_bits, PixelFormat format);

// Rec. 709 luminance (CV_32FC1) of a linear B, G, R image (CV_32FC3).
cv::Mat luminance(const cv::Mat& bgr);

// Packs sensor codes at `bits` (CV_8UC3 / CV_16UC3 B, G, R, or CV_8UC1 / CV_16UC1 for
// mono) into `format`'s layout. Throws omnilux::Error (kInvalidArgument) when the codes
// do not fit the format (colour codes for mono, more bits than the format holds).
cv::Mat pack_codes(const cv::Mat& codes, int bits, PixelFormat format);

}  // namespace omnilux
