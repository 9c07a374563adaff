#include "drivers/pixel_format.h"

#include <array>

#include <opencv2/core.hpp>

namespace omnilux {
namespace {

struct FormatInfo {
  PixelFormat format;
  std::string_view name;
  int bit_depth;
  int channels;
  bool bayer;
};

constexpr std::array<FormatInfo, 13> kFormats = {{
    {PixelFormat::kMono8, "mono8", 8, 1, false},
    {PixelFormat::kMono16, "mono16", 16, 1, false},
    {PixelFormat::kRgb8, "rgb8", 8, 3, false},
    {PixelFormat::kBgr8, "bgr8", 8, 3, false},
    {PixelFormat::kBayerRg8, "bayer_rg8", 8, 1, true},
    {PixelFormat::kBayerGb8, "bayer_gb8", 8, 1, true},
    {PixelFormat::kBayerGr8, "bayer_gr8", 8, 1, true},
    {PixelFormat::kBayerBg8, "bayer_bg8", 8, 1, true},
    {PixelFormat::kBayerRg16, "bayer_rg16", 16, 1, true},
    {PixelFormat::kBayerGb16, "bayer_gb16", 16, 1, true},
    {PixelFormat::kBayerGr16, "bayer_gr16", 16, 1, true},
    {PixelFormat::kBayerBg16, "bayer_bg16", 16, 1, true},
    {PixelFormat::kYuyv, "yuyv", 8, 2, false},
}};

const FormatInfo& info(PixelFormat format) {
  for (const FormatInfo& f : kFormats) {
    if (f.format == format) return f;
  }
  return kFormats[0];  // unreachable: every enumerator is in the table
}

}  // namespace

std::string_view pixel_format_name(PixelFormat format) { return info(format).name; }

std::optional<PixelFormat> parse_pixel_format(std::string_view name) {
  for (const FormatInfo& f : kFormats) {
    if (f.name == name) return f.format;
  }
  return std::nullopt;
}

const std::vector<std::string>& pixel_format_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const FormatInfo& f : kFormats) v.emplace_back(f.name);
    return v;
  }();
  return names;
}

int pixel_format_bit_depth(PixelFormat format) { return info(format).bit_depth; }
int pixel_format_channels(PixelFormat format) { return info(format).channels; }
bool pixel_format_is_bayer(PixelFormat format) { return info(format).bayer; }

std::string_view bayer_order(PixelFormat format) {
  const FormatInfo& f = info(format);
  // "bayer_rg8": the two letters after the prefix.
  return f.bayer ? f.name.substr(6, 2) : std::string_view();
}

int pixel_format_cv_type(PixelFormat format) {
  const FormatInfo& f = info(format);
  return CV_MAKETYPE(f.bit_depth == 16 ? CV_16U : CV_8U, f.channels);
}

}  // namespace omnilux
