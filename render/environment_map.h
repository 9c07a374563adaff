// Equirectangular (latitude–longitude) environment maps in pbrt-v3's convention, z up:
// column c of a W × H image spans φ ∈ [2πc/W, 2π(c+1)/W), φ measured from +x towards
// +y; row r spans θ ∈ [πr/H, π(r+1)/H), θ from +z (row 0 is the zenith). Pixel centres
// sit at integer coordinates, as everywhere in omnilux.
#pragma once

#include <filesystem>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "render/spherical_harmonics.h"

namespace omnilux {

// Direction through a (fractional) pixel position; unit length.
Eigen::Vector3d latlong_direction(const Eigen::Vector2d& pixel, cv::Size size);
// Pixel position of a direction (any length > 0); column in [-0.5, W - 0.5).
Eigen::Vector2d latlong_pixel(const Eigen::Vector3d& direction, cv::Size size);
// Solid angle of one pixel of row `row`: (2π / W)·(cos θ_top - cos θ_bottom). The
// pixels of an image sum to 4π.
double latlong_pixel_solid_angle(int row, cv::Size size);

class EnvironmentMap {
 public:
  // `bgr` is CV_32FC3 (B, G, R), width = 2 · height. Throws omnilux::Error
  // (kInvalidArgument) otherwise.
  explicit EnvironmentMap(cv::Mat bgr);
  // A Radiance .hdr or an OpenEXR file. Throws omnilux::Error (kNotFound, kInvalidInput
  // naming the file).
  static EnvironmentMap load(const std::filesystem::path& path);

  const cv::Mat& image() const { return bgr_; }
  cv::Size size() const { return bgr_.size(); }
  // Bilinear radiance (R, G, B) in a direction: wraps in φ, clamps in θ.
  Eigen::Vector3f radiance(const Eigen::Vector3d& direction) const;
  // Projection on nine spherical harmonics, every pixel weighted by its solid angle.
  Sh9 sh9() const;

 private:
  cv::Mat bgr_;
};

}  // namespace omnilux
