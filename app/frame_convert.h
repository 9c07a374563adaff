// A camera image in its native layout (drivers/pixel_format.h) as 8-bit BGR, the form the
// compositor, the outputs and the light meter use. Bayer mosaics are demosaiced
// (bilinear), 16-bit samples keep their top 8 bits, YUYV is converted with BT.601.
#pragma once

#include <opencv2/core.hpp>

#include "core/result.h"
#include "drivers/pixel_format.h"

namespace omnilux {

// kInvalidFrame when the image's type does not match the format.
Result<cv::Mat> to_bgr8(const cv::Mat& image, PixelFormat format);

}  // namespace omnilux
