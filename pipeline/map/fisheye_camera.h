// The fisheye camera of the paper: equidistant projection r = f·θ (Eq. 1) with an
// optional odd-polynomial distortion, and its pose in the world at one capture.
//
// Camera frame: optical axis +z, image x (columns) along +x, image y (rows) along +y,
// as OpenCV's. Pixel centres sit at integer coordinates: pixel (0, 0) covers
// [-0.5, 0.5]². The model is valid past 90° off the axis, up to theta_valid_max().
#pragma once

#include <array>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/problem.h"
#include "core/ray.h"

namespace omnilux {

struct FisheyeIntrinsics {
  int width = 0;       // image size in pixels
  int height = 0;
  double f_px = 0;     // pixels per radian off the axis
  double cx = 0;       // image centre (where the optical axis meets the image), pixels
  double cy = 0;
  // θ_d = θ·(1 + k1·θ² + k2·θ⁴ + …), r = f·θ_d. Empty: the ideal equidistant lens.
  std::vector<double> distortion;

  bool operator==(const FisheyeIntrinsics&) const = default;

  Problems validate() const;

  // An ideal equidistant lens whose image circle of `fov_deg` (full angle) just fits
  // the shorter side of a width × height image, centred.
  static FisheyeIntrinsics equidistant(int width, int height, double fov_deg);
};

// A world pose: the camera's projection centre and orientation in the world frame.
struct CameraPose {
  Eigen::Matrix3d world_from_camera = Eigen::Matrix3d::Identity();  // rotation
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();             // projection centre

  bool operator==(const CameraPose&) const = default;

  // From a config's position_m and rotation_deg (R = Rz(z)·Ry(y)·Rx(x), core/rotation.h).
  static CameraPose from_config(const std::array<double, 3>& position_m,
                                const std::array<double, 3>& rotation_deg);
};

class FisheyeCamera {
 public:
  // Throws omnilux::Error (kInvalidArgument) when the intrinsics do not validate.
  explicit FisheyeCamera(FisheyeIntrinsics intrinsics, CameraPose pose = {});

  const FisheyeIntrinsics& intrinsics() const { return intrinsics_; }
  const CameraPose& pose() const { return pose_; }
  void set_pose(const CameraPose& pose) { pose_ = pose; }

  // Largest angle off the axis the model describes: π, or less where the distortion
  // polynomial stops increasing (beyond it a radius has two angles).
  double theta_valid_max() const { return theta_valid_max_; }

  // Distorted angle θ_d(θ) and its inverse θ(θ_d) (Newton, bisection as its guard).
  double distort(double theta) const;
  std::optional<double> undistort(double theta_d) const;

  // Camera-frame direction (any length > 0) → pixel. Empty beyond theta_valid_max().
  std::optional<Eigen::Vector2d> project(const Eigen::Vector3d& direction_camera) const;
  // Pixel → unit camera-frame direction (Eq. 4). Empty beyond theta_valid_max().
  std::optional<Eigen::Vector3d> unproject(const Eigen::Vector2d& pixel) const;
  // Angle off the axis of a pixel, without building the direction. Empty as unproject.
  std::optional<double> theta_of_pixel(const Eigen::Vector2d& pixel) const;

  // World point → pixel (empty behind theta_valid_max() or at the centre itself).
  std::optional<Eigen::Vector2d> project_world(const Eigen::Vector3d& point_world) const;
  // Pixel → world ray from the projection centre (the paper's L(t) = C + t·v, Eq. 2).
  std::optional<Ray> ray(const Eigen::Vector2d& pixel) const;

  // Per-pixel angle off the axis (CV_32F, height × width); pixels outside the model's
  // field get +infinity.
  cv::Mat theta_map() const;
  // The pixels within `theta_max_rad` of the axis (CV_8UC1, 255 inside): the field a
  // bracket is planned for and the map is built from.
  cv::Mat field_mask(double theta_max_rad) const;

 private:
  FisheyeIntrinsics intrinsics_;
  CameraPose pose_;
  double theta_valid_max_ = 0;
  double theta_d_valid_max_ = 0;
};

}  // namespace omnilux
