#include "pipeline/map/fisheye_camera.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include <opencv2/core/utility.hpp>

#include "core/error.h"
#include "core/rotation.h"

namespace omnilux {
namespace {

constexpr double kPi = std::numbers::pi;
// Derivative samples over [0, π] when searching where the distortion stops increasing:
// fine enough that no wiggle of a polynomial with a handful of terms slips between two.
constexpr int kMonotonicitySamples = 4096;
// Newton stops when the step is below this (radians): far below the 1e-9 rad round trip.
constexpr double kNewtonStep = 1e-15;
constexpr int kNewtonIterations = 50;
constexpr int kBisectionIterations = 200;

// dθ_d/dθ = 1 + 3·k1·θ² + 5·k2·θ⁴ + …
double distortion_slope(const std::vector<double>& k, double theta) {
  double slope = 1;
  double power = 1;
  const double t2 = theta * theta;
  for (std::size_t i = 0; i < k.size(); ++i) {
    power *= t2;
    slope += static_cast<double>(2 * i + 3) * k[i] * power;
  }
  return slope;
}

}  // namespace

Problems FisheyeIntrinsics::validate() const {
  Problems problems;
  if (width <= 0) problems.push_back({"width", "must be positive"});
  if (height <= 0) problems.push_back({"height", "must be positive"});
  if (!(f_px > 0) || !std::isfinite(f_px)) problems.push_back({"f_px", "must be positive"});
  if (!std::isfinite(cx)) problems.push_back({"cx", "must be finite"});
  if (!std::isfinite(cy)) problems.push_back({"cy", "must be finite"});
  for (std::size_t i = 0; i < distortion.size(); ++i) {
    if (!std::isfinite(distortion[i])) {
      problems.push_back({"distortion[" + std::to_string(i) + "]", "must be finite"});
    }
  }
  return problems;
}

FisheyeIntrinsics FisheyeIntrinsics::equidistant(int width, int height, double fov_deg) {
  FisheyeIntrinsics in;
  in.width = width;
  in.height = height;
  in.cx = (width - 1) * 0.5;
  in.cy = (height - 1) * 0.5;
  const double half_fov = 0.5 * fov_deg * kPi / 180.0;
  in.f_px = half_fov > 0 ? 0.5 * std::min(width, height) / half_fov : 0;
  return in;
}

CameraPose CameraPose::from_config(const std::array<double, 3>& position_m,
                                   const std::array<double, 3>& rotation_deg) {
  CameraPose pose;
  pose.world_from_camera = rotation_from_euler_deg(rotation_deg);
  pose.position_m = Eigen::Vector3d(position_m[0], position_m[1], position_m[2]);
  return pose;
}

FisheyeCamera::FisheyeCamera(FisheyeIntrinsics intrinsics, CameraPose pose)
    : intrinsics_(std::move(intrinsics)), pose_(pose) {
  const Problems problems = intrinsics_.validate();
  if (!problems.empty()) {
    throw Error(ErrorCode::kInvalidArgument,
                "fisheye intrinsics: " + problems.front().field + ": " + problems.front().message);
  }
  // The model holds while θ_d increases with θ: find the first place it stops, up to π.
  const auto& k = intrinsics_.distortion;
  theta_valid_max_ = kPi;
  double prev = 0;
  for (int i = 1; !k.empty() && i <= kMonotonicitySamples; ++i) {
    const double theta = kPi * i / kMonotonicitySamples;
    if (distortion_slope(k, theta) <= 0) {
      double lo = prev;
      double hi = theta;
      for (int it = 0; it < kBisectionIterations && hi - lo > kNewtonStep; ++it) {
        const double mid = 0.5 * (lo + hi);
        (distortion_slope(k, mid) > 0 ? lo : hi) = mid;
      }
      theta_valid_max_ = lo;
      break;
    }
    prev = theta;
  }
  theta_d_valid_max_ = distort(theta_valid_max_);
}

double FisheyeCamera::distort(double theta) const {
  double factor = 1;
  double power = 1;
  const double t2 = theta * theta;
  for (double k : intrinsics_.distortion) {
    power *= t2;
    factor += k * power;
  }
  return theta * factor;
}

std::optional<double> FisheyeCamera::undistort(double theta_d) const {
  if (!(theta_d >= 0) || theta_d > theta_d_valid_max_) return std::nullopt;
  if (intrinsics_.distortion.empty()) return theta_d;
  // Newton from θ = θ_d; θ_d(θ) is increasing on [0, theta_valid_max], so bisection on
  // that bracket takes over whenever a step leaves it or the slope vanishes.
  double lo = 0;
  double hi = theta_valid_max_;
  double theta = std::min(theta_d, hi);
  for (int it = 0; it < kNewtonIterations; ++it) {
    const double g = distort(theta) - theta_d;
    (g < 0 ? lo : hi) = theta;
    const double slope = distortion_slope(intrinsics_.distortion, theta);
    double next = slope > 0 ? theta - g / slope : -1;
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    const double step = std::abs(next - theta);
    theta = next;
    if (step < kNewtonStep) return theta;
  }
  for (int it = 0; it < kBisectionIterations && hi - lo > kNewtonStep; ++it) {
    const double mid = 0.5 * (lo + hi);
    (distort(mid) < theta_d ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

std::optional<Eigen::Vector2d> FisheyeCamera::project(const Eigen::Vector3d& d) const {
  const double rho = std::hypot(d.x(), d.y());
  if (!(rho > 0) && !(d.z() > 0)) return std::nullopt;  // zero vector, or straight behind
  const double theta = std::atan2(rho, d.z());
  if (theta > theta_valid_max_) return std::nullopt;
  const double r = intrinsics_.f_px * distort(theta);
  // On the axis (rho = 0) the direction of the offset is irrelevant: r = 0.
  const double c = rho > 0 ? d.x() / rho : 1.0;
  const double s = rho > 0 ? d.y() / rho : 0.0;
  return Eigen::Vector2d(intrinsics_.cx + r * c, intrinsics_.cy + r * s);
}

std::optional<double> FisheyeCamera::theta_of_pixel(const Eigen::Vector2d& pixel) const {
  const double r = std::hypot(pixel.x() - intrinsics_.cx, pixel.y() - intrinsics_.cy);
  return undistort(r / intrinsics_.f_px);
}

std::optional<Eigen::Vector3d> FisheyeCamera::unproject(const Eigen::Vector2d& pixel) const {
  const double dx = pixel.x() - intrinsics_.cx;
  const double dy = pixel.y() - intrinsics_.cy;
  const double r = std::hypot(dx, dy);
  const auto theta = undistort(r / intrinsics_.f_px);
  if (!theta) return std::nullopt;
  const double s = std::sin(*theta);
  if (!(r > 0)) return Eigen::Vector3d(0, 0, 1);
  return Eigen::Vector3d(s * dx / r, s * dy / r, std::cos(*theta));
}

std::optional<Eigen::Vector2d> FisheyeCamera::project_world(const Eigen::Vector3d& point_world) const {
  return project(pose_.world_from_camera.transpose() * (point_world - pose_.position_m));
}

std::optional<Ray> FisheyeCamera::ray(const Eigen::Vector2d& pixel) const {
  const auto d = unproject(pixel);
  if (!d) return std::nullopt;
  return Ray{pose_.position_m, pose_.world_from_camera * *d};
}

cv::Mat FisheyeCamera::theta_map() const {
  cv::Mat theta(intrinsics_.height, intrinsics_.width, CV_32F);
  const float outside = std::numeric_limits<float>::infinity();
  // Rows are independent: on every core (a Newton inversion per pixel with distortion).
  cv::parallel_for_(cv::Range(0, theta.rows), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      auto* row = theta.ptr<float>(y);
      for (int x = 0; x < theta.cols; ++x) {
        const auto t = theta_of_pixel(Eigen::Vector2d(x, y));
        row[x] = t ? static_cast<float>(*t) : outside;
      }
    }
  });
  return theta;
}

cv::Mat FisheyeCamera::field_mask(double theta_max_rad) const {
  cv::Mat mask = theta_map() <= theta_max_rad;  // +infinity outside the model's field: never inside
  return mask;
}

}  // namespace omnilux
