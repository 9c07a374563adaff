// V4L2 pixel formats (fourcc codes) and omnilux's: which device formats can deliver a
// pixel format, and the conversion of one device buffer into a Frame image.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/result.h"
#include "drivers/pixel_format.h"

namespace omnilux {

// "YUYV", "MJPG", "GREY", ...: the four characters of a fourcc.
std::string fourcc_name(std::uint32_t fourcc);

// The device formats that can deliver `format`, best first: the format itself (lossless,
// no conversion), then ones converted on the host (YUYV, then MJPEG, for RGB/BGR/mono8).
std::vector<std::uint32_t> v4l2_candidates(PixelFormat format);

// True when a buffer of `fourcc` can be converted to `format`.
bool v4l2_can_deliver(std::uint32_t fourcc, PixelFormat format);

// The omnilux pixel format a device format is natively, if any (YUYV -> yuyv, GREY ->
// mono8, ...; MJPEG has none).
bool v4l2_native_format(std::uint32_t fourcc, PixelFormat* format);

// The geometry of a device buffer as the driver set it (VIDIOC_S_FMT).
struct V4l2Layout {
  std::uint32_t fourcc = 0;
  int width = 0;
  int height = 0;
  std::size_t bytes_per_line = 0;  // stride; 0 for compressed formats
  std::size_t size_image = 0;      // bytes of a full frame (the maximum for MJPEG)
};

// The bytes a complete frame of `layout` carries: height * bytes_per_line for raw formats,
// 0 (unknown, variable) for compressed ones.
std::size_t v4l2_expected_bytes(const V4l2Layout& layout);

// Converts `bytes_used` bytes of a device buffer into an image of `format` (its native
// layout, see pixel_format_cv_type). Fails with kInvalidFrame on a short buffer or a
// JPEG that does not decode to the negotiated size.
Result<cv::Mat> v4l2_convert(const V4l2Layout& layout, const void* data, std::size_t bytes_used,
                             PixelFormat format);

}  // namespace omnilux
