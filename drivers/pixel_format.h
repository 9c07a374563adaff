// Pixel formats the camera backends negotiate, with their config names.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace omnilux {

enum class PixelFormat {
  kMono8,
  kMono16,
  kRgb8,
  kBgr8,
  kBayerRg8,
  kBayerGb8,
  kBayerGr8,
  kBayerBg8,
  kBayerRg16,
  kBayerGb16,
  kBayerGr16,
  kBayerBg16,
  kYuyv,
};

// The config name: "mono8", "bayer_rg16", "yuyv", ...
std::string_view pixel_format_name(PixelFormat format);
std::optional<PixelFormat> parse_pixel_format(std::string_view name);
const std::vector<std::string>& pixel_format_names();

// Bits per stored sample (8 or 16) and samples per pixel (1, 2 for YUYV, or 3).
int pixel_format_bit_depth(PixelFormat format);
int pixel_format_channels(PixelFormat format);
bool pixel_format_is_bayer(PixelFormat format);
// A Bayer format's colours of the first two pixels of the first row, "rg", "gb", "gr" or
// "bg" (the names of [hdr] cfa); empty for the others.
std::string_view bayer_order(PixelFormat format);

// The OpenCV type of an image in this format's native layout, one cv::Mat element per
// pixel: CV_8UC1 (mono8, bayer*8), CV_16UC1 (mono16, bayer*16), CV_8UC3 (rgb8 in R,G,B
// order; bgr8 in B,G,R order), CV_8UC2 (yuyv: Y0 U, Y1 V, two bytes per pixel).
int pixel_format_cv_type(PixelFormat format);

}  // namespace omnilux
