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

// The first chunk of every PNG is IHDR; its big-endian width and height follow the
// signature, the chunk's length and its type.
constexpr std::size_t kIhdrTypeOffset = 12;
constexpr std::size_t kIhdrWidthOffset = 16;
constexpr std::size_t kIhdrHeightOffset = 20;
constexpr std::size_t kIhdrDepthOffset = 24;
constexpr std::size_t kIhdrColourOffset = 25;

std::uint32_t be32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | p[3];
}

std::string layout(std::uint64_t cols, std::uint64_t rows, int channels, std::size_t bits) {
  return fmt::format("{}x{}, {} channel(s) of {} bit", cols, rows, channels, bits);
}
std::string layout(const cv::Mat& m) {
  return layout(static_cast<std::uint64_t>(m.cols), static_cast<std::uint64_t>(m.rows), m.channels(),
                m.elemSize1() * 8);
}

// What cv::imdecode(IMREAD_UNCHANGED) makes of a PNG of this IHDR: grey 1 channel, colour
// and palette 3, with alpha 4; 16 bits stay 16, fewer become 8.
std::string header_layout(const std::vector<std::uint8_t>& bytes, std::uint32_t cols, std::uint32_t rows) {
  const std::uint8_t colour = bytes[kIhdrColourOffset];
  const int channels = colour == 2 || colour == 3 ? 3 : colour == 4 || colour == 6 ? 4 : 1;
  return layout(cols, rows, channels, bytes[kIhdrDepthOffset] == 16 ? 16 : 8);
}

std::string mismatch(const std::string& image_layout, PixelFormat format, int width, int height) {
  const int stored_type = format == PixelFormat::kYuyv ? CV_8UC1 : pixel_format_cv_type(format);
  return fmt::format("image is {}, the manifest says {}x{} {} ({} channel(s) of {} bit)", image_layout, width, height,
                     pixel_format_name(format), CV_MAT_CN(stored_type), CV_ELEM_SIZE1(stored_type) * 8);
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
  const bool yuyv = format == PixelFormat::kYuyv;
  const int stored_type = yuyv ? CV_8UC1 : pixel_format_cv_type(format);
  const int stored_width = yuyv ? 2 * width : width;
  // The decoder allocates the size the header claims: a header that disagrees with the
  // manifest is refused before that.
  const char ihdr[] = "IHDR";
  if (bytes.size() < kIhdrColourOffset + 1 || !std::equal(ihdr, ihdr + 4, bytes.begin() + kIhdrTypeOffset)) {
    return fail(ErrorCode::kInvalidInput, "not a PNG file (no IHDR chunk first)");
  }
  const std::uint32_t header_width = be32(&bytes[kIhdrWidthOffset]);
  const std::uint32_t header_height = be32(&bytes[kIhdrHeightOffset]);
  if (header_width != static_cast<std::uint32_t>(stored_width) || header_height != static_cast<std::uint32_t>(height)) {
    return fail(ErrorCode::kInvalidInput,
                mismatch(header_layout(bytes, header_width, header_height), format, width, height));
  }
  cv::Mat decoded;
  try {
    decoded = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    decoded.release();
  }
  if (decoded.empty()) return fail(ErrorCode::kInvalidInput, "corrupt PNG (it does not decode)");
  if (decoded.type() != stored_type || decoded.cols != stored_width || decoded.rows != height) {
    return fail(ErrorCode::kInvalidInput, mismatch(layout(decoded), format, width, height));
  }
  if (format == PixelFormat::kRgb8) cv::cvtColor(decoded, decoded, cv::COLOR_BGR2RGB);
  else if (yuyv) decoded = decoded.reshape(2, height);
  return decoded;
}

}  // namespace omnilux
