#include "drivers/v4l2/v4l2_format.h"

#include <array>
#include <cstring>

#include <linux/videodev2.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace omnilux {
namespace {

struct NativeFormat {
  std::uint32_t fourcc;
  PixelFormat format;
};

constexpr std::array<NativeFormat, 13> kNative = {{
    {V4L2_PIX_FMT_GREY, PixelFormat::kMono8},
    {V4L2_PIX_FMT_Y16, PixelFormat::kMono16},
    {V4L2_PIX_FMT_RGB24, PixelFormat::kRgb8},
    {V4L2_PIX_FMT_BGR24, PixelFormat::kBgr8},
    {V4L2_PIX_FMT_SRGGB8, PixelFormat::kBayerRg8},
    {V4L2_PIX_FMT_SGBRG8, PixelFormat::kBayerGb8},
    {V4L2_PIX_FMT_SGRBG8, PixelFormat::kBayerGr8},
    {V4L2_PIX_FMT_SBGGR8, PixelFormat::kBayerBg8},
    {V4L2_PIX_FMT_SRGGB16, PixelFormat::kBayerRg16},
    {V4L2_PIX_FMT_SGBRG16, PixelFormat::kBayerGb16},
    {V4L2_PIX_FMT_SGRBG16, PixelFormat::kBayerGr16},
    {V4L2_PIX_FMT_SBGGR16, PixelFormat::kBayerBg16},
    {V4L2_PIX_FMT_YUYV, PixelFormat::kYuyv},
}};

bool converts_on_host(PixelFormat format) {
  return format == PixelFormat::kRgb8 || format == PixelFormat::kBgr8 || format == PixelFormat::kMono8;
}

std::uint32_t native_fourcc(PixelFormat format) {
  for (const NativeFormat& n : kNative) {
    if (n.format == format) return n.fourcc;
  }
  return 0;
}

Failure invalid_frame(const std::string& message) { return fail(ErrorCode::kInvalidFrame, message); }

// Copies rows of `row_bytes` from a buffer with stride `stride` into a dense Mat.
cv::Mat copy_rows(const V4l2Layout& layout, const void* data, int type, std::size_t row_bytes) {
  cv::Mat out(layout.height, layout.width, type);
  const auto* src = static_cast<const unsigned char*>(data);
  for (int y = 0; y < layout.height; ++y) {
    std::memcpy(out.ptr(y), src + static_cast<std::size_t>(y) * layout.bytes_per_line, row_bytes);
  }
  return out;
}

}  // namespace

std::string fourcc_name(std::uint32_t fourcc) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    s[i] = (c >= 32 && c < 127) ? c : '?';
  }
  return s;
}

std::vector<std::uint32_t> v4l2_candidates(PixelFormat format) {
  std::vector<std::uint32_t> out;
  out.push_back(native_fourcc(format));
  if (format == PixelFormat::kRgb8) out.push_back(V4L2_PIX_FMT_BGR24);
  if (format == PixelFormat::kBgr8) out.push_back(V4L2_PIX_FMT_RGB24);
  if (converts_on_host(format)) {
    out.push_back(V4L2_PIX_FMT_YUYV);
    out.push_back(V4L2_PIX_FMT_MJPEG);
  }
  return out;
}

bool v4l2_native_format(std::uint32_t fourcc, PixelFormat* format) {
  for (const NativeFormat& n : kNative) {
    if (n.fourcc == fourcc) {
      *format = n.format;
      return true;
    }
  }
  return false;
}

bool v4l2_can_deliver(std::uint32_t fourcc, PixelFormat format) {
  for (std::uint32_t candidate : v4l2_candidates(format)) {
    if (candidate == fourcc) return true;
  }
  return false;
}

std::size_t v4l2_expected_bytes(const V4l2Layout& layout) {
  if (layout.fourcc == V4L2_PIX_FMT_MJPEG) return 0;
  return static_cast<std::size_t>(layout.height) * layout.bytes_per_line;
}

Result<cv::Mat> v4l2_convert(const V4l2Layout& layout, const void* data, std::size_t bytes_used,
                             PixelFormat format) {
  const std::string what = fourcc_name(layout.fourcc) + " " + std::to_string(layout.width) + "x" +
                           std::to_string(layout.height);
  if (layout.fourcc == V4L2_PIX_FMT_MJPEG) {
    if (bytes_used == 0) return invalid_frame("empty " + what + " buffer");
    const cv::Mat encoded(1, static_cast<int>(bytes_used), CV_8UC1, const_cast<void*>(data));
    const cv::Mat bgr = cv::imdecode(encoded, format == PixelFormat::kMono8 ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR);
    if (bgr.empty()) return invalid_frame("corrupt " + what + " frame: the JPEG does not decode");
    if (bgr.cols != layout.width || bgr.rows != layout.height) {
      return invalid_frame("corrupt " + what + " frame: the JPEG is " + std::to_string(bgr.cols) + "x" +
                           std::to_string(bgr.rows));
    }
    if (format == PixelFormat::kRgb8) {
      cv::Mat rgb;
      cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
      return rgb;
    }
    return bgr;
  }

  const std::size_t expected = v4l2_expected_bytes(layout);
  if (bytes_used < expected) {
    return invalid_frame("short " + what + " buffer: " + std::to_string(bytes_used) + " of " +
                         std::to_string(expected) + " bytes");
  }
  PixelFormat device_format;
  if (!v4l2_native_format(layout.fourcc, &device_format)) {
    return fail(ErrorCode::kUnsupported, "device format " + fourcc_name(layout.fourcc) + " is not supported");
  }
  const int device_type = pixel_format_cv_type(device_format);
  const std::size_t row_bytes = static_cast<std::size_t>(layout.width) * CV_ELEM_SIZE(device_type);
  if (layout.bytes_per_line < row_bytes) {
    return invalid_frame("bad " + what + " layout: " + std::to_string(layout.bytes_per_line) +
                         " bytes per line for " + std::to_string(row_bytes) + " bytes of pixels");
  }
  cv::Mat native = copy_rows(layout, data, device_type, row_bytes);
  if (device_format == format) return native;

  cv::Mat out;
  if (device_format == PixelFormat::kYuyv) {
    const int code = format == PixelFormat::kRgb8   ? cv::COLOR_YUV2RGB_YUYV
                     : format == PixelFormat::kBgr8 ? cv::COLOR_YUV2BGR_YUYV
                                                    : cv::COLOR_YUV2GRAY_YUYV;
    cv::cvtColor(native, out, code);
    return out;
  }
  if ((device_format == PixelFormat::kRgb8 && format == PixelFormat::kBgr8) ||
      (device_format == PixelFormat::kBgr8 && format == PixelFormat::kRgb8)) {
    cv::cvtColor(native, out, cv::COLOR_RGB2BGR);
    return out;
  }
  return fail(ErrorCode::kUnsupported, "cannot convert " + fourcc_name(layout.fourcc) + " to " +
                                           std::string(pixel_format_name(format)));
}

}  // namespace omnilux
