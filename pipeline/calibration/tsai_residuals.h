// The residuals of Tsai calibration, templated for Ceres' automatic differentiation.
// Private to pipeline/: tsai_calibration.cpp optimises them, calibration_report.cpp
// takes their Jacobian at the optimum for the parameter uncertainties.
#pragma once

#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include <ceres/jet.h>
#include <ceres/rotation.h>

#include "pipeline/calibration/calibration_point.h"
#include "pipeline/calibration/calibration_report.h"
#include "pipeline/calibration/tsai_camera.h"

namespace omnilux::tsai_detail {

// The full parameter vector, in the order the optimiser sees it.
enum Param { kRx, kRy, kRz, kTx, kTy, kTz, kF, kKappa1, kCx, kCy, kSx, kParamCount };
using Params = std::array<double, kParamCount>;


inline Params params_from_camera(const TsaiCamera& camera) {
  Params p{};
  const Eigen::Matrix3d R = camera.R;  // column-major, as ceres' rotation functions want
  ceres::RotationMatrixToAngleAxis(R.data(), &p[kRx]);
  for (int i = 0; i < 3; ++i) p[kTx + i] = camera.T[i];
  const TsaiIntrinsics& k = camera.intrinsics;
  p[kF] = k.f;
  p[kKappa1] = k.kappa1;
  p[kCx] = k.cx;
  p[kCy] = k.cy;
  p[kSx] = k.sx;
  return p;
}

// The camera of `p`, with the constants (sensor, image size) of `constants`.
inline TsaiCamera camera_from_params(const Params& p, const TsaiIntrinsics& constants) {
  TsaiCamera camera;
  camera.intrinsics = constants;
  ceres::AngleAxisToRotationMatrix(&p[kRx], camera.R.data());
  camera.T = {p[kTx], p[kTy], p[kTz]};
  camera.intrinsics.f = p[kF];
  camera.intrinsics.kappa1 = p[kKappa1];
  camera.intrinsics.cx = p[kCx];
  camera.intrinsics.cy = p[kCy];
  camera.intrinsics.sx = p[kSx];
  return camera;
}

// The cameras that are physically possible for a set of points: f (sensor units) and the
// image centre (pixels) within bounds. A trial step that leaves it is rejected, so that
// the optimiser cannot run along the flat f / Tz valley of a weakly tilted board to an
// orthographic (f -> infinity) or collapsed (f -> 0) camera.
struct Region {
  double f_min = 0, f_max = std::numeric_limits<double>::infinity();
  double cx_min = -std::numeric_limits<double>::infinity(), cx_max = std::numeric_limits<double>::infinity();
  double cy_min = -std::numeric_limits<double>::infinity(), cy_max = std::numeric_limits<double>::infinity();

  bool contains(double f, double cx, double cy) const {
    return f > f_min && f < f_max && cx >= cx_min && cx <= cx_max && cy >= cy_min && cy <= cy_max;
  }
};

// The physically possible cameras for these points (Region): f in pixels between
// kMinFocalImageRatio and kMaxFocalImageRatio times the image's larger side, the image centre in
// the image. Without an image size, the points' extent stands for the image, and the
// centre may lie within that extent again on each side.
// A result within this factor of an f bound ran to the region's edge: the optimum lies
// outside, at f -> 0 or f -> infinity.
inline constexpr double kEdgeFactor = 2;

inline Region physical_region(const CalibrationPoints& points, const TsaiIntrinsics& k) {
  Region region;
  double size = 0;
  if (k.width > 0 && k.height > 0) {
    region.cx_min = 0;
    region.cx_max = k.width - 1;
    region.cy_min = 0;
    region.cy_max = k.height - 1;
    size = std::max(k.width, k.height);
  } else {
    Eigen::Vector2d lo = points.front().pixel, hi = lo;
    for (const CalibrationPoint& p : points) {
      lo = lo.cwiseMin(p.pixel);
      hi = hi.cwiseMax(p.pixel);
    }
    const Eigen::Vector2d extent = hi - lo;
    region.cx_min = lo.x() - extent.x();
    region.cx_max = hi.x() + extent.x();
    region.cy_min = lo.y() - extent.y();
    region.cy_max = hi.y() + extent.y();
    size = std::max(extent.x(), extent.y());
  }
  // The start is inside, whatever the user gave.
  region.cx_min = std::min(region.cx_min, k.cx);
  region.cx_max = std::max(region.cx_max, k.cx);
  region.cy_min = std::min(region.cy_min, k.cy);
  region.cy_max = std::max(region.cy_max, k.cy);
  region.f_min = kMinFocalImageRatio * size * k.dpy;
  region.f_max = kMaxFocalImageRatio * size * k.dpy;
  return region;
}

inline double scalar_part(double v) { return v; }
template <typename T, int N>
double scalar_part(const ceres::Jet<T, N>& v) {
  return v.a;
}

// distorted_radius_ratio for any scalar: the root is found in double, then one Newton
// step in T carries the implicit-function derivative dg/ds = -g³ / (3 s g² + 1).
template <typename T>
T distortion_ratio(const T& s) {
  using std::sqrt;
  bool clamped = false;
  const double g0 = distorted_radius_ratio(scalar_part(s), &clamped);
  if (clamped) return T(1.0) / sqrt(T(-3.0) * s);
  return T(g0) - (s * (g0 * g0 * g0) + T(g0 - 1.0)) / (T(3.0 * g0 * g0) * s + T(1.0));
}

// Residual vector of every point for a subset of the parameters: `free` lists the
// indices of the optimised ones, the others stay at `base`; x[i] is parameter free[i]
// in units of scale[i], so that the optimiser sees numbers of order one. Shaped for
// ceres::TinySolverAutoDiffFunction.
template <int N>
class Residuals {
 public:
  using Scalar = double;
  enum { NUM_RESIDUALS = Eigen::Dynamic, NUM_PARAMETERS = N };

  Residuals(const CalibrationPoints& points, const TsaiIntrinsics& constants, const Params& base,
            const std::array<int, N>& free, const std::array<double, N>& scale, TsaiCost space)
      : points_(points), constants_(constants), base_(base), free_(free), scale_(scale), space_(space) {}

  // Adds two residuals weight · (cx - cx0), weight · (cy - cy0): a Gaussian prior on the
  // image centre, with weight = (the cost's noise per residual) / (the prior's sigma).
  void set_centre_prior(double cx0, double cy0, double weight) {
    prior_ = true;
    cx0_ = cx0;
    cy0_ = cy0;
    prior_weight_ = weight;
  }

  void set_region(const Region& region) { region_ = region; }

  int NumResiduals() const { return 2 * static_cast<int>(points_.size()) + (prior_ ? 2 : 0); }

  template <typename T>
  bool operator()(const T* x, T* residuals) const {
    std::array<T, kParamCount> p;
    for (int i = 0; i < kParamCount; ++i) p[i] = T(base_[i]);
    for (int i = 0; i < N; ++i) p[free_[i]] = x[i] * scale_[i];
    const T& f = p[kF];
    const T& kappa1 = p[kKappa1];
    const T& cx = p[kCx];
    const T& cy = p[kCy];
    const T& sx = p[kSx];
    // A trial step that puts a point behind the camera, or leaves the region, costs so
    // much that the optimiser rejects it.
    constexpr double kBehindCamera = 1e10;
    if (!region_.contains(scalar_part(f), scalar_part(cx), scalar_part(cy))) {
      for (int i = 0; i < NumResiduals(); ++i) residuals[i] = T(kBehindCamera);
      return true;
    }
    // The rotation once per evaluation, not its sines per point.
    T R[9];
    ceres::AngleAxisToRotationMatrix(&p[kRx], ceres::RowMajorAdapter3x3(R));
    for (size_t i = 0; i < points_.size(); ++i) {
      const Eigen::Vector3d& w = points_[i].world;
      T c[3];
      for (int row = 0; row < 3; ++row) {
        c[row] = R[3 * row] * w.x() + R[3 * row + 1] * w.y() + R[3 * row + 2] * w.z() + p[kTx + row];
      }
      T* r = residuals + 2 * i;
      if (!(scalar_part(c[2]) > 0)) {
        r[0] = r[1] = T(kBehindCamera);
        continue;
      }
      const T xu = f * c[0] / c[2];
      const T yu = f * c[1] / c[2];
      const double u = points_[i].pixel.x(), v = points_[i].pixel.y();
      if (space_ == TsaiCost::kImagePixels) {
        const T g = distortion_ratio(kappa1 * (xu * xu + yu * yu));
        r[0] = xu * g * sx / constants_.dpx + cx - u;
        r[1] = yu * g / constants_.dpy + cy - v;
      } else {
        const T xd = constants_.dpx * (u - cx) / sx;
        const T yd = constants_.dpy * (v - cy);
        const T factor = T(1.0) + kappa1 * (xd * xd + yd * yd);
        r[0] = xu - xd * factor;
        r[1] = yu - yd * factor;
      }
    }
    if (prior_) {
      T* r = residuals + 2 * points_.size();
      r[0] = prior_weight_ * (cx - cx0_);
      r[1] = prior_weight_ * (cy - cy0_);
    }
    return true;
  }

 private:
  const CalibrationPoints& points_;
  const TsaiIntrinsics& constants_;
  Params base_;
  std::array<int, N> free_;
  std::array<double, N> scale_;
  TsaiCost space_;
  Region region_;
  bool prior_ = false;
  double cx0_ = 0, cy0_ = 0, prior_weight_ = 0;
};

// Residuals and their Jacobian with respect to every parameter, at `p`.
inline void residuals_and_jacobian(const CalibrationPoints& points, const TsaiIntrinsics& constants, const Params& p,
                                   Eigen::VectorXd& residuals, Eigen::MatrixXd& jacobian,
                                   TsaiCost cost = TsaiCost::kImagePixels) {
  using Jet = ceres::Jet<double, kParamCount>;
  std::array<int, kParamCount> all;
  std::array<double, kParamCount> unit;
  for (int i = 0; i < kParamCount; ++i) {
    all[i] = i;
    unit[i] = 1.0;
  }
  const Residuals<kParamCount> functor(points, constants, p, all, unit, cost);
  std::array<Jet, kParamCount> x;
  for (int i = 0; i < kParamCount; ++i) x[i] = Jet(p[i], i);
  std::vector<Jet> r(functor.NumResiduals());
  functor(x.data(), r.data());
  residuals.resize(r.size());
  jacobian.resize(r.size(), kParamCount);
  for (size_t i = 0; i < r.size(); ++i) {
    residuals[i] = r[i].a;
    jacobian.row(i) = r[i].v.transpose();
  }
}

}  // namespace omnilux::tsai_detail
