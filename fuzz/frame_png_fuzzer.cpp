// A recorded frame's PNG, decoded as the replay driver decodes it. The first byte picks
// the manifest's pixel format; the manifest's size is the one the PNG's header claims,
// so that the decoder gets past the size checks.
#include <array>
#include <vector>

#include "drivers/frame_png.h"
#include "fuzz_input.h"

namespace {

constexpr std::array kFormats = {
    omnilux::PixelFormat::kMono8,     omnilux::PixelFormat::kMono16,    omnilux::PixelFormat::kRgb8,
    omnilux::PixelFormat::kBgr8,      omnilux::PixelFormat::kBayerRg8,  omnilux::PixelFormat::kBayerRg16,
    omnilux::PixelFormat::kYuyv,
};

// The IHDR chunk's big-endian width and height follow the signature and the chunk's
// length and type.
constexpr std::size_t kIhdrWidthOffset = 16;
// A header claiming more is given a small manifest size instead (and refused): a
// recording of frames that large is allowed, but decoding one outgrows a fuzzing
// process's memory limit without finding anything.
constexpr std::int64_t kMaxFramePixels = std::int64_t{4096} * 4096;
constexpr int kSmallSide = 16;

int be32(const std::uint8_t* p) {
  const std::uint32_t v = (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | p[3];
  return static_cast<int>(v & 0x7fffffffu);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace omnilux;
  if (size < 1 || size > fuzz::kMaxBinaryBytes) return 0;
  const PixelFormat format = kFormats[data[0] % kFormats.size()];
  const std::vector<std::uint8_t> bytes(data + 1, data + size);
  int width = 1, height = 1;
  if (bytes.size() >= kIhdrWidthOffset + 8) {
    width = be32(&bytes[kIhdrWidthOffset]);
    height = be32(&bytes[kIhdrWidthOffset + 4]);
    if (format == PixelFormat::kYuyv) width /= 2;
    if (std::int64_t{width} * height > kMaxFramePixels || width < 1 || height < 1) width = height = kSmallSide;
  }
  fuzz::check_failure(decode_frame_png(bytes, format, width, height), data, size);
  return 0;
}
