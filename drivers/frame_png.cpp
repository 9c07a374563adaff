#include "drivers/frame_png.h"

#include <algorithm>
#include <array>
#include <fstream>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace omnilux {
namespace {

constexpr std::array<std::uint8_t, 8> kPngSignature = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
// The last chunk of every PNG: length 0, "IEND", its CRC. Its absence means truncation.
constexpr std::array<std::uint8_t, 12> kPngEnd = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xae, 0x42, 0x60, 0x82};

std::string layout(const cv::Mat& m) {
  return fmt::format("{}x{}, {} channel(s) of {} bit", m.cols, m.rows, m.channels(), m.elemSize1() * 8);
}

}  // namespace

Result<std::vector<std::uint8_t>> encode_frame_png(const cv::Mat& image, PixelFormat format) {
  if (image.empty() || image.type() != pixel_format_cv_type(format)) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("a {} image cannot be {} ({})", image.empty() ? "empty" : "mismatched",
                            pixel_format_name(format), image.empty() ? std::string("no pixels") : layout(image)));
  }
  cv::Mat stored;
  if (format == PixelFormat::kRgb8) cv::cvtColor(image, stored, cv::COLOR_RGB2BGR);  // imwrite takes B, G, R
  else if (format == PixelFormat::kYuyv) stored = image.clone().reshape(1, image.rows);
  else stored = image;
  std::vector<std::uint8_t> bytes;
  // Level 1: a fraction of the default's time for files a few percent larger.
  if (!cv::imencode(".png", stored, bytes, {cv::IMWRITE_PNG_COMPRESSION, 1})) {
    return fail(ErrorCode::kInternal, "PNG encoding failed");
  }
  return bytes;
}

Status write_frame_png(const std::filesystem::path& path, const cv::Mat& image, PixelFormat format) {
  Result<std::vector<std::uint8_t>> bytes = encode_frame_png(image, format);
  if (!bytes.ok()) return fail(bytes.error().code, path.string() + ": " + bytes.error().message);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes->data()), static_cast<std::streamsize>(bytes->size()));
  out.close();
  if (!out) return fail(ErrorCode::kIo, path.string() + ": cannot write the file");
  return {};
}

Result<cv::Mat> decode_frame_png(const std::vector<std::uint8_t>& bytes, PixelFormat format, int width, int height) {
  if (bytes.size() < kPngSignature.size() + kPngEnd.size() ||
      !std::equal(kPngSignature.begin(), kPngSignature.end(), bytes.begin())) {
    return fail(ErrorCode::kInvalidInput, "not a PNG file");
  }
  if (!std::equal(kPngEnd.begin(), kPngEnd.end(), bytes.end() - kPngEnd.size())) {
    return fail(ErrorCode::kInvalidInput, "truncated PNG (no IEND chunk at the end)");
  }
  cv::Mat decoded;
  try {
    decoded = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    decoded.release();
  }
  if (decoded.empty()) return fail(ErrorCode::kInvalidInput, "corrupt PNG (it does not decode)");
  const bool yuyv = format == PixelFormat::kYuyv;
  const int stored_type = yuyv ? CV_8UC1 : pixel_format_cv_type(format);
  const int stored_width = yuyv ? 2 * width : width;
  if (decoded.type() != stored_type || decoded.cols != stored_width || decoded.rows != height) {
    const cv::Mat expected(1, 1, stored_type);
    return fail(ErrorCode::kInvalidInput,
                fmt::format("image is {}, the manifest says {}x{} {} ({} channel(s) of {} bit)", layout(decoded),
                            width, height, pixel_format_name(format), expected.channels(),
                            expected.elemSize1() * 8));
  }
  if (format == PixelFormat::kRgb8) cv::cvtColor(decoded, decoded, cv::COLOR_BGR2RGB);
  else if (yuyv) decoded = decoded.reshape(2, height);
  return decoded;
}

}  // namespace omnilux
