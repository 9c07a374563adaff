// Lens falloff of the fisheye camera and its compensation (the paper's Eq. 12).
//
// A fisheye pixel at θ off the axis records the scene radiance times a relative
// response that is 1 on the axis: (1+θ²)²·cos³(atan θ)·cos θ for the paper's lens
// (sato1999), 1 (none), or a measured flat-field image (flat_field). Compensation
// divides by it. The factor goes to zero at 90°, so pixels beyond θ_max, or whose
// factor is below kMinFalloffFactor, are masked instead of divided by almost nothing.
#pragma once

#include <filesystem>

#include <opencv2/core.hpp>

#include "pipeline/map/fisheye_camera.h"
#include "pipeline/map/map_options.h"

namespace omnilux {

// Smallest relative response that is divided by (a gain of at most 1000); below it the
// pixel is masked.
inline constexpr double kMinFalloffFactor = 1e-3;

// (1+θ²)²·cos³(atan θ)·cos θ, which simplifies to sqrt(1+θ²)·cos θ. Negative past 90°.
double sato1999_falloff(double theta);

// An image with the pixels it may be trusted at.
struct MaskedImage {
  cv::Mat image;  // CV_32FC1 or CV_32FC3; masked pixels are 0
  cv::Mat mask;   // CV_8UC1, 255 where valid
};

class LensFalloff {
 public:
  static LensFalloff sato1999();
  static LensFalloff none();
  // `flat_field` is the camera's image of a uniform source (1 or 3 channels, any depth),
  // normalised here by its mean over a small disc around the image centre.
  // Throws omnilux::Error (kInvalidInput) when the centre is not positive.
  static LensFalloff flat_field(const cv::Mat& flat_field, const FisheyeIntrinsics& intrinsics);
  // From [map] options; reads flat_field_file (relative to `base_dir`) when selected.
  // Throws omnilux::Error naming the file when it cannot be read.
  static LensFalloff from_options(const MapOptions& options, const FisheyeIntrinsics& intrinsics,
                                  const std::filesystem::path& base_dir = {});

  FalloffModel model() const { return model_; }

  // Relative response per pixel, CV_32FC1 (CV_32FC3 for a colour flat field); 0 where
  // the fisheye model does not reach. What a simulated lens multiplies radiance by.
  cv::Mat response_map(const FisheyeCamera& camera) const;

  // image / response at pixels with θ <= theta_max_rad and response >= kMinFalloffFactor;
  // 0 and masked elsewhere. `image` is CV_32FC1 or CV_32FC3 of the camera's size.
  // Builds a FalloffTable each call: keep one to compensate many images of one lens.
  MaskedImage compensate(const cv::Mat& image, const FisheyeCamera& camera, double theta_max_rad) const;

 private:
  friend class FalloffTable;
  LensFalloff(FalloffModel model, cv::Mat flat) : model_(model), flat_(std::move(flat)) {}

  cv::Mat response_from_theta(const cv::Mat& theta) const;

  FalloffModel model_;
  cv::Mat flat_;  // normalised flat field (kFlatField only)
};

// What compensation needs of one lens, computed once: the response and the mask of the
// pixels it divides (θ <= theta_max_rad and response >= kMinFalloffFactor). Per pixel it
// costs a θ (a Newton inversion with distortion) and the falloff's transcendentals, far
// more than the division itself, and depends on the lens only. Immutable once built.
class FalloffTable {
 public:
  // Throws omnilux::Error (kInvalidArgument) for a flat field of another size.
  FalloffTable(const LensFalloff& falloff, const FisheyeCamera& camera, double theta_max_rad);

  const FisheyeIntrinsics& intrinsics() const { return intrinsics_; }
  double theta_max_rad() const { return theta_max_rad_; }
  const cv::Mat& response() const { return response_; }  // as LensFalloff::response_map
  const cv::Mat& mask() const { return mask_; }          // CV_8UC1, 255 where divided

  // As LensFalloff::compensate, bit for bit. Throws omnilux::Error (kInvalidArgument) on
  // a wrong image type or size.
  MaskedImage compensate(const cv::Mat& image) const;

 private:
  FisheyeIntrinsics intrinsics_;
  double theta_max_rad_ = 0;
  cv::Mat response_;
  cv::Mat mask_;
};

}  // namespace omnilux
