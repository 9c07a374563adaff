#include "core/exr_io.h"

#include <cstdint>
#include <exception>
#include <system_error>

#include <ImathBox.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <opencv2/core.hpp>
#include <unistd.h>

namespace omnilux {
namespace {

namespace fs = std::filesystem;

constexpr float kHalfMax = 65504.0F;  // largest finite IEEE half
// A header claiming more pixels than this is treated as corrupt rather than allocated
// (2^28 pixels of float RGB are 3 GiB).
constexpr std::int64_t kMaxPixels = std::int64_t{1} << 28;

bool is_colour_channel(const std::string& name) { return name == "R" || name == "G" || name == "B"; }

// The slice of channel `channel` of a CV_32F or CV_16F matrix.
Imf::Slice channel_slice(cv::Mat& mat, int channel) {
  const Imf::PixelType type = mat.depth() == CV_16F ? Imf::HALF : Imf::FLOAT;
  char* base = mat.ptr<char>() + channel * mat.elemSize1();
  return Imf::Slice(type, base, mat.elemSize(), mat.step[0]);
}

}  // namespace

const ExrPlane* ExrImage::plane(const std::string& name) const {
  for (const ExrPlane& p : planes) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

Status write_exr(const fs::path& path, const ExrImage& image, ExrPixelType pixel_type) {
  const std::string where = path.string() + ": ";
  if (image.bgr.empty() || image.bgr.type() != CV_32FC3) {
    return fail(ErrorCode::kInvalidArgument, where + "the colour image must be a non-empty CV_32FC3");
  }
  for (std::size_t i = 0; i < image.planes.size(); ++i) {
    const ExrPlane& p = image.planes[i];
    if (p.name.empty() || is_colour_channel(p.name)) {
      return fail(ErrorCode::kInvalidArgument, where + "plane " + std::to_string(i) + " needs a name other than R, G, B");
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (image.planes[j].name == p.name) {
        return fail(ErrorCode::kInvalidArgument, where + "plane '" + p.name + "' appears twice");
      }
    }
    if (p.values.type() != CV_32FC1 || p.values.size() != image.bgr.size()) {
      return fail(ErrorCode::kInvalidArgument,
                  where + "plane '" + p.name + "' must be CV_32FC1 of the colour image's size");
    }
  }

  const bool half = pixel_type == ExrPixelType::kHalf;
  // OpenEXR converts pixel types on reading only: half channels need half memory.
  // Clamp first so that overflow saturates instead of becoming Inf.
  auto prepared = [&](const cv::Mat& m) {
    if (!half) return m;
    cv::Mat clamped;
    cv::min(m, kHalfMax, clamped);
    cv::max(clamped, -kHalfMax, clamped);
    cv::Mat halves;
    clamped.convertTo(halves, CV_16F);  // IEEE binary16, the layout of Imath::half
    return halves;
  };
  cv::Mat bgr = prepared(image.bgr);
  std::vector<cv::Mat> planes;
  planes.reserve(image.planes.size());
  for (const ExrPlane& p : image.planes) planes.push_back(prepared(p.values));

  const fs::path partial = fs::path(path.string() + ".partial-" + std::to_string(::getpid()));
  try {
    Imf::Header header(image.bgr.cols, image.bgr.rows);
    header.compression() = Imf::ZIP_COMPRESSION;
    const Imf::PixelType file_type = half ? Imf::HALF : Imf::FLOAT;
    Imf::FrameBuffer frame;
    // Memory is B, G, R: R is channel 2.
    const char* names[3] = {"B", "G", "R"};
    for (int c = 0; c < 3; ++c) {
      header.channels().insert(names[c], Imf::Channel(file_type));
      frame.insert(names[c], channel_slice(bgr, c));
    }
    for (std::size_t i = 0; i < planes.size(); ++i) {
      header.channels().insert(image.planes[i].name, Imf::Channel(file_type));
      frame.insert(image.planes[i].name, channel_slice(planes[i], 0));
    }
    {
      Imf::OutputFile out(partial.c_str(), header);
      out.setFrameBuffer(frame);
      out.writePixels(image.bgr.rows);
    }
    fs::rename(partial, path);
  } catch (const std::exception& e) {
    std::error_code ignored;
    fs::remove(partial, ignored);
    return fail(ErrorCode::kIo, where + "cannot write: " + e.what());
  }
  return {};
}

Result<ExrImage> read_exr(const fs::path& path) {
  const std::string where = path.string() + ": ";
  std::error_code ec;
  if (!fs::exists(path, ec)) return fail(ErrorCode::kNotFound, where + "no such file");
  if (!fs::is_regular_file(path, ec)) return fail(ErrorCode::kInvalidInput, where + "not a regular file");
  try {
    Imf::InputFile in(path.c_str());
    const Imath::Box2i window = in.header().dataWindow();
    const std::int64_t width = std::int64_t{window.max.x} - window.min.x + 1;
    const std::int64_t height = std::int64_t{window.max.y} - window.min.y + 1;
    if (width <= 0 || height <= 0 || width * height > kMaxPixels) {
      return fail(ErrorCode::kInvalidInput, where + "implausible data window " + std::to_string(width) + " x " +
                                                std::to_string(height));
    }
    const Imf::ChannelList& channels = in.header().channels();
    for (const char* name : {"R", "G", "B"}) {
      if (channels.findChannel(name) == nullptr) {
        return fail(ErrorCode::kInvalidInput, where + "no '" + name + "' channel: not an RGB image");
      }
    }
    if (!in.isComplete()) {
      return fail(ErrorCode::kInvalidInput, where + "truncated: not every scanline is present");
    }

    ExrImage image;
    image.bgr.create(static_cast<int>(height), static_cast<int>(width), CV_32FC3);
    Imf::FrameBuffer frame;
    auto insert = [&](const char* name, cv::Mat& mat, int channel) {
      char* base = mat.ptr<char>() + channel * sizeof(float);
      frame.insert(name, Imf::Slice::Make(Imf::FLOAT, base, window, mat.elemSize(), mat.step[0]));
    };
    insert("B", image.bgr, 0);
    insert("G", image.bgr, 1);
    insert("R", image.bgr, 2);
    for (auto it = channels.begin(); it != channels.end(); ++it) {
      if (it.channel().xSampling != 1 || it.channel().ySampling != 1) {
        return fail(ErrorCode::kInvalidInput, where + "channel '" + it.name() + "' is subsampled (unsupported)");
      }
      if (is_colour_channel(it.name())) continue;
      image.planes.push_back({it.name(), cv::Mat(image.bgr.size(), CV_32FC1)});
    }
    for (ExrPlane& p : image.planes) insert(p.name.c_str(), p.values, 0);
    in.setFrameBuffer(frame);
    in.readPixels(window.min.y, window.max.y);
    return image;
  } catch (const std::exception& e) {
    return fail(ErrorCode::kInvalidInput, where + "cannot read: " + e.what());
  }
}

}  // namespace omnilux
