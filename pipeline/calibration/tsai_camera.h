// Tsai's camera model (Tsai 1987) in the terms of Willson's reference implementation
// (Tsai 3.0b3): a pinhole with first-order radial distortion κ1 about the image centre.
//
//   camera    x_c = R x_w + T                       (R, T: camera_from_world)
//   sensor    Xu = f x_c / z_c,  Yu = f y_c / z_c   (undistorted, sensor units)
//   lens      Xu = Xd (1 + κ1 rd²),  rd² = Xd² + Yd² (the distortion is defined from the
//             distorted side, so distorting needs the root of a cubic, undistorting not)
//   frame     Xf = Xd sx / dpx + Cx,  Yf = Yd / dpy + Cy  (pixels)
//
// The camera's x axis runs along increasing columns, y along increasing rows, z forward.
// Pixel coordinates put the centre of pixel (i, j) at (i, j), as OpenCV does. The maths
// is unit-agnostic: f, dx, dy, dpx and dpy share one length unit (mm in Willson's files,
// pixels when dx = dy = 1) and κ1 is in that unit⁻²; T is in world units (metres in
// omnilux).
#pragma once

#include <string>

#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>

#include "core/problem.h"
#include "core/ray.h"
#include "core/result.h"

namespace omnilux {

// The physically possible focal lengths, in pixels, as multiples of the image's larger
// side: a pinhole's field of view of 170° across the image, and of 0.3° (Willson's long
// lens is 19 times its image width).
inline constexpr double kMinFocalImageRatio = 0.05;
inline constexpr double kMaxFocalImageRatio = 200;

struct TsaiIntrinsics {
  double f = 1.0;       // effective focal length (sensor units)
  double kappa1 = 0.0;  // first-order radial distortion (sensor units⁻²)
  double cx = 0.0;      // image centre: centre of distortion and piercing point (pixels)
  double cy = 0.0;
  double sx = 1.0;      // horizontal scale uncertainty of the frame grabber
  double dx = 1.0;      // sensor element size in x and y (sensor units per element)
  double dy = 1.0;
  double dpx = 1.0;     // effective frame-buffer pixel size: dpx = dx ncx / nfx, dpy = dy
  double dpy = 1.0;
  double ncx = 1.0;     // sensor elements in x
  double nfx = 1.0;     // frame-buffer pixels in x
  int width = 0;        // image size in pixels; 0: unknown
  int height = 0;

  bool operator==(const TsaiIntrinsics&) const = default;

  // Sensor constants in Willson's terms; dpx and dpy follow from them.
  static TsaiIntrinsics from_sensor(double ncx, double nfx, double dx, double dy, int width, int height);

  Problems validate() const;
};

// Ratio g = Rd / Ru of the distorted to the undistorted radius, for s = κ1 Ru²: the
// smallest positive root of s g³ + g - 1 = 0 (Willson's Cardan closed form, or Newton
// from the series where |s| is small, as lens distortion is; polished by a last Newton
// step). For κ1 < 0 there is no root beyond the maximum barrel-distortion radius
// (s < -4/27): the ratio is clamped to that radius, as Willson's release does, and
// `clamped` says so.
double distorted_radius_ratio(double s, bool* clamped = nullptr);

// Undistorted → distorted sensor coordinates (the cubic) and back (explicit).
Eigen::Vector2d distort_sensor(const Eigen::Vector2d& undistorted, double kappa1, bool* clamped = nullptr);
Eigen::Vector2d undistort_sensor(const Eigen::Vector2d& distorted, double kappa1);

struct TsaiCamera {
  TsaiIntrinsics intrinsics;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // camera_from_world rotation
  Eigen::Vector3d T = Eigen::Vector3d::Zero();      // camera_from_world translation (world units)

  // Frame-buffer pixel of a world point. A point on or behind the plane z_c = 0 has no
  // image: NaN. A point beyond the maximum barrel-distortion radius lands on that
  // radius (see distorted_radius_ratio).
  Eigen::Vector2d project(const Eigen::Vector3d& world) const;

  // The world-space ray whose points image at `pixel`: origin the camera centre, unit
  // direction. Closed form (undistorting is explicit in Tsai's model); the renderer
  // calls it for every viewport pixel.
  Ray ray_through_pixel(const Eigen::Vector2d& pixel) const;

  // Pixel ↔ sensor plane coordinates (distorted), in sensor units.
  Eigen::Vector2d sensor_from_pixel(const Eigen::Vector2d& pixel) const;
  Eigen::Vector2d pixel_from_sensor(const Eigen::Vector2d& sensor) const;

  Eigen::Vector3d centre() const { return -R.transpose() * T; }  // in world coordinates

  // f in frame-buffer pixels along y (f / dpy) and along x (f sx / dpx).
  double focal_px_y() const { return intrinsics.f / intrinsics.dpy; }
  double focal_px_x() const { return intrinsics.f * intrinsics.sx / intrinsics.dpx; }

  bool operator==(const TsaiCamera&) const = default;
};

// A distortion-free camera (dx = dy = 1, so f is in pixels) at `position` looking at
// `target`, with `up` pointing up in the image, its image centre in the middle of a
// width × height image. Throws omnilux::Error (kInvalidArgument) when the position
// equals the target, `up` is parallel to the view direction, or focal_px, width or
// height is not positive.
TsaiCamera look_at_camera(const Eigen::Vector3d& position, const Eigen::Vector3d& target,
                          const Eigen::Vector3d& up, double focal_px, int width, int height,
                          double kappa1 = 0.0);

// Willson's roll-pitch-yaw angles: R = Rz(rz) Ry(ry) Rx(rx).
Eigen::Matrix3d rotation_from_rpy(const Eigen::Vector3d& rpy);
Eigen::Vector3d rpy_from_rotation(const Eigen::Matrix3d& R);

// JSON: the top-level keys f, kappa1, cx, cy, sx, R (3 × 3 rows, camera_from_world), T,
// sensor {ncx, nfx, dx, dy, dpx, dpy}, image_size [w, h]. Calibration adds rms_px,
// verdict and its report beside them.
nlohmann::json tsai_camera_to_json(const TsaiCamera& camera);
// `source` names the file in error messages.
Result<TsaiCamera> tsai_camera_from_json(const nlohmann::json& json, const std::string& source);

// Writes the camera's keys, then every key of `extra` (an object), to `path`.
Status save_tsai_camera(const std::string& path, const TsaiCamera& camera);
Status save_tsai_camera(const std::string& path, const TsaiCamera& camera, const nlohmann::json& extra);
Result<TsaiCamera> load_tsai_camera(const std::string& path);

}  // namespace omnilux
