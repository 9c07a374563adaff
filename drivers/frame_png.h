// Frames as lossless PNG files, in their native layout: mono and Bayer as 8- or 16-bit
// grey (the mosaic is kept, not demosaiced), rgb8 and bgr8 as 8-bit colour PNGs with
// true colours, YUYV as an 8-bit grey image twice as wide (its bytes, Y0 U Y1 V ...).
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include <opencv2/core.hpp>

#include "core/result.h"
#include "drivers/pixel_format.h"

namespace omnilux {

// kInvalidArgument when the image does not have the layout of `format`.
Result<std::vector<std::uint8_t>> encode_frame_png(const cv::Mat& image, PixelFormat format);
// kIo when the file cannot be written.
Status write_frame_png(const std::filesystem::path& path, const cv::Mat& image, PixelFormat format);

// Decodes PNG bytes into the native layout of `format` and checks the size. Failure
// (kInvalidInput) messages say what is wrong without naming a file.
Result<cv::Mat> decode_frame_png(const std::vector<std::uint8_t>& bytes, PixelFormat format, int width, int height);

}  // namespace omnilux
