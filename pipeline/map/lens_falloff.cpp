#include "pipeline/map/lens_falloff.h"

#include <cmath>
#include <numbers>
#include <string>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace omnilux {
namespace {

// Radius of the disc around the image centre whose mean normalises a flat field: a few
// pixels average out its noise while the falloff there is still negligible.
constexpr double kFlatCentreRadiusPx = 4.0;

}  // namespace

double sato1999_falloff(double theta) {
  const double t2 = 1 + theta * theta;
  const double c = std::cos(std::atan(theta));
  return t2 * t2 * c * c * c * std::cos(theta);
}

LensFalloff LensFalloff::sato1999() { return LensFalloff(FalloffModel::kSato1999, {}); }
LensFalloff LensFalloff::none() { return LensFalloff(FalloffModel::kNone, {}); }

LensFalloff LensFalloff::flat_field(const cv::Mat& flat_field, const FisheyeIntrinsics& in) {
  if (flat_field.empty() || (flat_field.channels() != 1 && flat_field.channels() != 3)) {
    throw Error(ErrorCode::kInvalidInput, "flat field: expected a 1- or 3-channel image");
  }
  if (flat_field.cols != in.width || flat_field.rows != in.height) {
    throw Error(ErrorCode::kInvalidInput,
                "flat field: size " + std::to_string(flat_field.cols) + "x" + std::to_string(flat_field.rows) +
                    " differs from the fisheye image's " + std::to_string(in.width) + "x" +
                    std::to_string(in.height));
  }
  cv::Mat flat;
  flat_field.convertTo(flat, CV_32F);
  cv::Mat disc = cv::Mat::zeros(flat.size(), CV_8U);
  cv::circle(disc, cv::Point(static_cast<int>(std::lround(in.cx)), static_cast<int>(std::lround(in.cy))),
             static_cast<int>(kFlatCentreRadiusPx), cv::Scalar(255), cv::FILLED);
  const cv::Scalar centre = cv::mean(flat, disc);
  for (int c = 0; c < flat.channels(); ++c) {
    if (!(centre[c] > 0) || !std::isfinite(centre[c])) {
      throw Error(ErrorCode::kInvalidInput, "flat field: not positive at the image centre");
    }
  }
  cv::divide(flat, centre, flat);
  return LensFalloff(FalloffModel::kFlatField, flat);
}

LensFalloff LensFalloff::from_options(const MapOptions& options, const FisheyeIntrinsics& intrinsics,
                                      const std::filesystem::path& base_dir) {
  switch (options.falloff) {
    case FalloffModel::kSato1999:
      return sato1999();
    case FalloffModel::kNone:
      return none();
    case FalloffModel::kFlatField: {
      std::filesystem::path path = options.flat_field_file;
      if (path.is_relative() && !base_dir.empty()) path = base_dir / path;
      const cv::Mat image = cv::imread(path.string(), cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
      if (image.empty()) {
        throw Error(ErrorCode::kInvalidInput, path.string() + ": map.flat_field_file: cannot read the image");
      }
      try {
        return flat_field(image, intrinsics);
      } catch (const Error& e) {
        throw Error(e.code(), path.string() + ": map.flat_field_file: " + e.what());
      }
    }
  }
  throw Error(ErrorCode::kInternal, "unknown falloff model");
}

cv::Mat LensFalloff::response_map(const FisheyeCamera& camera) const { return response_from_theta(camera.theta_map()); }

cv::Mat LensFalloff::response_from_theta(const cv::Mat& theta) const {
  if (model_ == FalloffModel::kFlatField) {
    cv::Mat response = flat_.clone();
    response.setTo(cv::Scalar::all(0), theta == std::numeric_limits<float>::infinity());
    return response;
  }
  cv::Mat response(theta.size(), CV_32F);
  cv::parallel_for_(cv::Range(0, theta.rows), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      const auto* t = theta.ptr<float>(y);
      auto* out = response.ptr<float>(y);
      for (int x = 0; x < theta.cols; ++x) {
        if (!std::isfinite(t[x])) {
          out[x] = 0;
        } else {
          out[x] = model_ == FalloffModel::kNone ? 1.0f : static_cast<float>(sato1999_falloff(t[x]));
        }
      }
    }
  });
  return response;
}

MaskedImage LensFalloff::compensate(const cv::Mat& image, const FisheyeCamera& camera, double theta_max_rad) const {
  return FalloffTable(*this, camera, theta_max_rad).compensate(image);
}

FalloffTable::FalloffTable(const LensFalloff& falloff, const FisheyeCamera& camera, double theta_max_rad)
    : intrinsics_(camera.intrinsics()), theta_max_rad_(theta_max_rad) {
  if (falloff.model_ == FalloffModel::kFlatField && falloff.flat_.size() != cv::Size(intrinsics_.width, intrinsics_.height)) {
    throw Error(ErrorCode::kInvalidArgument, "falloff compensation: flat field size differs from the fisheye model");
  }
  const cv::Mat theta = camera.theta_map();
  response_ = falloff.response_from_theta(theta);
  mask_ = cv::Mat::zeros(theta.size(), CV_8U);
  const int response_channels = response_.channels();
  for (int y = 0; y < theta.rows; ++y) {
    const auto* t = theta.ptr<float>(y);
    const auto* r = response_.ptr<float>(y);
    auto* m = mask_.ptr<uchar>(y);
    for (int x = 0; x < theta.cols; ++x) {
      if (!(t[x] <= theta_max_rad)) continue;
      bool valid = true;
      for (int c = 0; c < response_channels; ++c) valid &= r[x * response_channels + c] >= kMinFalloffFactor;
      if (valid) m[x] = 255;
    }
  }
}

MaskedImage FalloffTable::compensate(const cv::Mat& image) const {
  if (image.depth() != CV_32F || (image.channels() != 1 && image.channels() != 3)) {
    throw Error(ErrorCode::kInvalidArgument, "falloff compensation: expected a CV_32FC1 or CV_32FC3 image");
  }
  if (image.cols != intrinsics_.width || image.rows != intrinsics_.height) {
    throw Error(ErrorCode::kInvalidArgument, "falloff compensation: image size differs from the fisheye model");
  }
  const int response_channels = response_.channels();
  if (image.channels() != response_channels && response_channels != 1) {
    throw Error(ErrorCode::kInvalidArgument, "falloff compensation: colour flat field on a grey image");
  }
  const int channels = image.channels();
  MaskedImage out{cv::Mat::zeros(image.size(), image.type()), mask_.clone()};
  for (int y = 0; y < image.rows; ++y) {
    const auto* src = image.ptr<float>(y);
    const auto* r = response_.ptr<float>(y);
    const auto* m = mask_.ptr<uchar>(y);
    auto* dst = out.image.ptr<float>(y);
    for (int x = 0; x < image.cols; ++x) {
      if (!m[x]) continue;
      for (int c = 0; c < channels; ++c) {
        dst[x * channels + c] = src[x * channels + c] / r[x * response_channels + (response_channels == 1 ? 0 : c)];
      }
    }
  }
  return out;
}

}  // namespace omnilux
