// OpenEXR image I/O: a linear RGB image plus optional named single-channel planes.
//
// In memory the colour image is a cv::Mat of type CV_32FC3 in OpenCV's channel order,
// B, G, R (channel 0 is blue), like every other cv::Mat colour image in omnilux; in the
// file the channels are the standard "R", "G", "B". Extra planes ("mask", ...) are
// CV_32FC1 of the same size and are stored as channels of those names.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "core/result.h"

namespace omnilux {

// Pixel type of the channels in the file. Memory is always float32.
enum class ExrPixelType {
  kFloat,  // 32-bit IEEE float: exact
  kHalf,   // 16-bit IEEE half: 11 significant bits (relative step 2^-11), |v| <= 65504
};

struct ExrPlane {
  std::string name;  // channel name in the file; not "R", "G" or "B"
  cv::Mat values;    // CV_32FC1, the size of the colour image
};

struct ExrImage {
  cv::Mat bgr;                  // CV_32FC3, B, G, R in memory (R, G, B channels in the file)
  std::vector<ExrPlane> planes;  // extra single-channel planes, in file order on reading

  // The plane of this name, or nullptr.
  const ExrPlane* plane(const std::string& name) const;
};

// Writes `image` to `path` (ZIP compressed, scanlines). The file is written next to its
// destination and renamed into place, so a reader never sees a partial file. With
// kHalf, finite values beyond the half range saturate at ±65504 instead of becoming
// infinite. Fails with kInvalidArgument on a wrong type, size or name, kIo when the
// file cannot be written.
Status write_exr(const std::filesystem::path& path, const ExrImage& image,
                 ExrPixelType pixel_type = ExrPixelType::kFloat);

// Reads an EXR file with R, G and B channels (any pixel type; converted to float) and
// every other channel as a plane. Fails with kNotFound when the file is missing,
// kInvalidInput (message: file and what is wrong) when it is truncated, corrupt, or has
// no R, G, B channels, or subsampled channels.
Result<ExrImage> read_exr(const std::filesystem::path& path);

}  // namespace omnilux
