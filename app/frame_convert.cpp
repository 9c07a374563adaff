#include "app/frame_convert.h"

#include <string>

#include <opencv2/imgproc.hpp>

namespace omnilux {

namespace {

// OpenCV names a Bayer pattern after the second row's second and third pixels, so a
// sensor whose first row starts R, G ("RGGB") is OpenCV's BayerBG.
int bayer_code(PixelFormat format) {
  switch (format) {
    case PixelFormat::kBayerRg8:
    case PixelFormat::kBayerRg16:
      return cv::COLOR_BayerBG2BGR;
    case PixelFormat::kBayerGb8:
    case PixelFormat::kBayerGb16:
      return cv::COLOR_BayerGR2BGR;
    case PixelFormat::kBayerGr8:
    case PixelFormat::kBayerGr16:
      return cv::COLOR_BayerGB2BGR;
    case PixelFormat::kBayerBg8:
    case PixelFormat::kBayerBg16:
      return cv::COLOR_BayerRG2BGR;
    default:
      return -1;
  }
}

cv::Mat top_eight_bits(const cv::Mat& image16) {
  cv::Mat out;
  image16.convertTo(out, CV_MAKETYPE(CV_8U, image16.channels()), 1.0 / 256.0);
  return out;
}

}  // namespace

Result<cv::Mat> to_bgr8(const cv::Mat& image, PixelFormat format) {
  if (image.empty() || image.type() != pixel_format_cv_type(format)) {
    return fail(ErrorCode::kInvalidFrame, "a " + std::string(pixel_format_name(format)) +
                                              " frame must be a non-empty image of its type");
  }
  cv::Mat out;
  switch (format) {
    case PixelFormat::kBgr8:
      return image;
    case PixelFormat::kRgb8:
      cv::cvtColor(image, out, cv::COLOR_RGB2BGR);
      return out;
    case PixelFormat::kMono8:
      cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
      return out;
    case PixelFormat::kMono16:
      cv::cvtColor(top_eight_bits(image), out, cv::COLOR_GRAY2BGR);
      return out;
    case PixelFormat::kYuyv:
      cv::cvtColor(image, out, cv::COLOR_YUV2BGR_YUYV);
      return out;
    default:
      break;
  }
  const int code = bayer_code(format);
  if (code < 0) return fail(ErrorCode::kUnsupported, "no conversion to BGR for " + std::string(pixel_format_name(format)));
  if (pixel_format_bit_depth(format) == 16) {
    cv::Mat bgr16;
    cv::cvtColor(image, bgr16, code);
    return top_eight_bits(bgr16);
  }
  cv::cvtColor(image, out, code);
  return out;
}

}  // namespace omnilux
