#include "sim/frame_format.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace omnilux {
namespace {

bool is_mono(PixelFormat f) { return f == PixelFormat::kMono8 || f == PixelFormat::kMono16; }

// Channel (B = 0, G = 1, R = 2) of a Bayer site: `pattern` is the 2 × 2 tile read row by
// row, as the format's name spells it.
int bayer_channel(PixelFormat f, int x, int y) {
  static constexpr int kRggb[4] = {2, 1, 1, 0}, kGbrg[4] = {1, 0, 2, 1}, kGrbg[4] = {1, 2, 0, 1},
                       kBggr[4] = {0, 1, 1, 2};
  const int site = (y % 2) * 2 + (x % 2);
  switch (f) {
    case PixelFormat::kBayerRg8:
    case PixelFormat::kBayerRg16:
      return kRggb[site];
    case PixelFormat::kBayerGb8:
    case PixelFormat::kBayerGb16:
      return kGbrg[site];
    case PixelFormat::kBayerGr8:
    case PixelFormat::kBayerGr16:
      return kGrbg[site];
    default:
      return kBggr[site];
  }
}

std::uint8_t clamp_byte(double v) { return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L)); }

}  // namespace

int effective_bit_depth(int sensor_bits, PixelFormat format) {
  return std::min(sensor_bits, pixel_format_bit_depth(format));
}

bool sensor_supports(int sensor_bits, PixelFormat format) {
  return pixel_format_bit_depth(format) == 8 || sensor_bits > 8;
}

cv::Mat luminance(const cv::Mat& bgr) {
  if (bgr.type() != CV_32FC3) throw Error(ErrorCode::kInvalidArgument, "luminance: the image must be CV_32FC3");
  cv::Mat y;
  cv::transform(bgr, y, cv::Matx13f(0.0722f, 0.7152f, 0.2126f));
  return y;
}

cv::Mat pack_codes(const cv::Mat& codes, int bits, PixelFormat format) {
  const int format_bits = pixel_format_bit_depth(format);
  const bool mono_codes = codes.channels() == 1;
  if (bits > format_bits || bits < 1 || mono_codes != is_mono(format) ||
      (codes.depth() != CV_8U && codes.depth() != CV_16U) || (codes.channels() != 1 && codes.channels() != 3)) {
    throw Error(ErrorCode::kInvalidArgument, "pack_codes: " + std::to_string(bits) + "-bit codes with " +
                                                 std::to_string(codes.channels()) + " channels do not fit " +
                                                 std::string(pixel_format_name(format)));
  }
  if (format == PixelFormat::kBgr8) return codes.clone();
  if (format == PixelFormat::kRgb8) {
    cv::Mat rgb;
    cv::cvtColor(codes, rgb, cv::COLOR_BGR2RGB);
    return rgb;
  }
  const int shift = format_bits - bits;
  auto code_at = [&](int y, int x, int channel) -> int {
    return codes.depth() == CV_8U ? codes.ptr<std::uint8_t>(y)[x * codes.channels() + channel]
                                  : codes.ptr<std::uint16_t>(y)[x * codes.channels() + channel];
  };
  cv::Mat out(codes.size(), pixel_format_cv_type(format));
  for (int y = 0; y < codes.rows; ++y) {
    for (int x = 0; x < codes.cols; ++x) {
      switch (format) {
        case PixelFormat::kYuyv:
          break;  // below, two pixels at a time
        default: {
          const int c = is_mono(format) ? 0 : bayer_channel(format, x, y);
          const int v = code_at(y, x, c) << shift;
          if (format_bits == 8) {
            out.ptr<std::uint8_t>(y)[x] = static_cast<std::uint8_t>(v);
          } else {
            out.ptr<std::uint16_t>(y)[x] = static_cast<std::uint16_t>(v);
          }
        }
      }
    }
    if (format == PixelFormat::kYuyv) {
      // BT.601 limited range (what V4L2 cameras send); chroma from the pair's mean.
      auto* p = out.ptr<std::uint8_t>(y);
      for (int x = 0; x < codes.cols; x += 2) {
        const int x1 = std::min(x + 1, codes.cols - 1);
        double r[2], g[2], b[2];
        for (int k = 0; k < 2; ++k) {
          const int xx = k ? x1 : x;
          b[k] = code_at(y, xx, 0);
          g[k] = code_at(y, xx, 1);
          r[k] = code_at(y, xx, 2);
        }
        const double rm = (r[0] + r[1]) / 2, gm = (g[0] + g[1]) / 2, bm = (b[0] + b[1]) / 2;
        const std::uint8_t u = clamp_byte(128 - 0.1482 * rm - 0.2910 * gm + 0.4392 * bm);
        const std::uint8_t v = clamp_byte(128 + 0.4392 * rm - 0.3678 * gm - 0.0714 * bm);
        for (int k = 0; k < 2 && x + k < codes.cols; ++k) {
          p[2 * (x + k)] = clamp_byte(16 + 0.2568 * r[k] + 0.5041 * g[k] + 0.0979 * b[k]);
          p[2 * (x + k) + 1] = k == 0 ? u : v;
        }
      }
    }
  }
  return out;
}

}  // namespace omnilux
