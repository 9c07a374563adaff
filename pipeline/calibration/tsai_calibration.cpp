#include "pipeline/calibration/tsai_calibration.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <variant>

#include <Eigen/QR>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <ceres/tiny_solver.h>
#include <ceres/tiny_solver_autodiff_function.h>
#include <fmt/format.h>

#include "core/error.h"
#include "core/log.h"
#include "pipeline/calibration/tsai_residuals.h"

namespace omnilux {
namespace {

using namespace tsai_detail;

double rad_to_deg(double rad) { return rad * 180.0 / std::numbers::pi; }

[[noreturn]] void reject(const std::string& reason) { throw Error(ErrorCode::kInvalidInput, "Tsai calibration: " + reason); }

// Least squares M a = b through a column-scaled pivoting QR; nullopt when M is rank
// deficient.
std::optional<Eigen::VectorXd> least_squares(const Eigen::MatrixXd& M, const Eigen::VectorXd& b) {
  Eigen::VectorXd norms = M.colwise().norm().transpose();
  if ((norms.array() == 0).any()) return std::nullopt;
  const Eigen::MatrixXd Ms = M * norms.cwiseInverse().asDiagonal();
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(Ms);
  // Unit columns: a pivot below this relative size means dependent columns.
  constexpr double kRankThreshold = 1e-10;
  qr.setThreshold(kRankThreshold);
  if (qr.rank() < M.cols()) return std::nullopt;
  return Eigen::VectorXd(qr.solve(b).cwiseQuotient(norms));
}

Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& M) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

// The linear stages' result: a pose and f, with κ1 = 0.
struct LinearStart {
  Eigen::Matrix3d R;
  Eigen::Vector3d T;
  double f = 0;
  double sx = 1;
};

// Why the linear stage could not give f (the board is too close to fronto-parallel).
struct Inseparable {
  double tilt_deg;
};

// Sensor-plane coordinates Xd, Yd of the measured pixels (Willson's cc_compute_Xd_Yd).
std::vector<Eigen::Vector2d> distorted_sensor(const CalibrationPoints& points, const TsaiIntrinsics& k, double sx) {
  std::vector<Eigen::Vector2d> d;
  d.reserve(points.size());
  for (const CalibrationPoint& p : points) d.emplace_back(k.dpx * (p.pixel.x() - k.cx) / sx, k.dpy * (p.pixel.y() - k.cy));
  return d;
}

size_t farthest_from_centre(const std::vector<Eigen::Vector2d>& d) {
  size_t far = 0;
  for (size_t i = 1; i < d.size(); ++i) {
    if (d[i].squaredNorm() > d[far].squaredNorm()) far = i;
  }
  return far;
}

// f and Tz with κ1 = 0 from R, Tx, Ty: Yd (r4 x + r5 y + r6 z + Ty) f⁻¹... linear in f, Tz.
std::optional<Eigen::Vector2d> approximate_f_and_tz(const CalibrationPoints& points,
                                                    const std::vector<Eigen::Vector2d>& d, const Eigen::Matrix3d& R,
                                                    double Ty) {
  const int n = static_cast<int>(points.size());
  Eigen::MatrixXd M(n, 2);
  Eigen::VectorXd b(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d& w = points[i].world;
    M(i, 0) = R.row(1).dot(w) + Ty;
    M(i, 1) = -d[i].y();
    b(i) = R.row(2).dot(w) * d[i].y();
  }
  const auto a = least_squares(M, b);
  if (!a) return std::nullopt;
  return Eigen::Vector2d((*a)[0], (*a)[1]);
}

// Tsai's coplanar linear stage (Willson's cc_compute_U, _Tx_and_Ty, _R, _approximate_f_and_Tz).
std::variant<LinearStart, Inseparable> coplanar_start(const CalibrationPoints& points, const TsaiIntrinsics& k,
                                                      const TsaiCalibrationOptions& options) {
  const std::vector<Eigen::Vector2d> d = distorted_sensor(points, k, k.sx);
  const int n = static_cast<int>(points.size());
  Eigen::MatrixXd M(n, 5);
  Eigen::VectorXd b(n);
  for (int i = 0; i < n; ++i) {
    const double x = points[i].world.x(), y = points[i].world.y();
    M.row(i) << d[i].y() * x, d[i].y() * y, d[i].y(), -d[i].x() * x, -d[i].x() * y;
    b(i) = d[i].x();
  }
  const auto U = least_squares(M, b);
  if (!U) reject("the points are degenerate (collinear, or all at one image point): the linear stage has no solution");
  const double r1p = (*U)[0], r2p = (*U)[1], r4p = (*U)[3], r5p = (*U)[4];
  // Ty² is the smaller root of det² t² - Sr t + 1 = 0; written as 2 / (Sr + sqrt(...))
  // it needs none of Willson's special cases for det -> 0.
  const double Sr = r1p * r1p + r2p * r2p + r4p * r4p + r5p * r5p;
  const double det = r1p * r5p - r4p * r2p;
  const double ty2 = 2.0 / (Sr + std::sqrt(std::max(0.0, Sr * Sr - 4.0 * det * det)));  // Sr > 0: U has rank 5

  const size_t far = farthest_from_centre(d);
  double Ty = std::sqrt(ty2);
  {
    const Eigen::Vector3d& w = points[far].world;
    const double xc = (r1p * w.x() + r2p * w.y() + (*U)[2]) * Ty;
    const double yc = (r4p * w.x() + r5p * w.y()) * Ty + Ty;
    if (std::signbit(xc) != std::signbit(d[far].x()) || std::signbit(yc) != std::signbit(d[far].y())) Ty = -Ty;
  }
  const double r1 = r1p * Ty, r2 = r2p * Ty, Tx = (*U)[2] * Ty, r4 = r4p * Ty, r5 = r5p * Ty;
  const double r3 = std::sqrt(std::max(0.0, 1.0 - r1 * r1 - r2 * r2));
  double r6 = std::sqrt(std::max(0.0, 1.0 - r4 * r4 - r5 * r5));
  if (!std::signbit(r1 * r4 + r2 * r5)) r6 = -r6;
  Eigen::Matrix3d R;
  R << r1, r2, r3, r4, r5, r6, r2 * r6 - r3 * r5, r3 * r4 - r1 * r6, r1 * r5 - r2 * r4;

  const double tilt_deg = rad_to_deg(std::acos(std::clamp(std::abs(R(2, 2)), 0.0, 1.0)));
  if (tilt_deg < options.quality.min_tilt_deg) return Inseparable{tilt_deg};
  auto ftz = approximate_f_and_tz(points, d, R, Ty);
  if (!ftz) return Inseparable{tilt_deg};
  if ((*ftz)[0] < 0) {
    // The other solution of the orthonormal completion (r3, r6 have their signs swapped).
    R(0, 2) = -R(0, 2);
    R(1, 2) = -R(1, 2);
    R(2, 0) = -R(2, 0);
    R(2, 1) = -R(2, 1);
    ftz = approximate_f_and_tz(points, d, R, Ty);
    if (!ftz) return Inseparable{tilt_deg};
    if ((*ftz)[0] < 0) {
      if (tilt_deg < options.quality.weak_tilt_deg) return Inseparable{tilt_deg};
      reject("f comes out negative for both orientations: the world points are mirrored with respect to the "
             "image (a left-handed world frame?)");
    }
  }
  LinearStart start;
  start.R = nearest_rotation(R);
  start.T = {Tx, Ty, (*ftz)[1]};
  start.f = (*ftz)[0];
  start.sx = k.sx;
  return start;
}

// Tsai's non-coplanar linear stage (Willson's ncc_compute_U, _Tx_and_Ty, _sx, _better_R, ...).
LinearStart noncoplanar_start(const CalibrationPoints& points, const TsaiIntrinsics& k) {
  std::vector<Eigen::Vector2d> d = distorted_sensor(points, k, k.sx);
  const int n = static_cast<int>(points.size());
  Eigen::MatrixXd M(n, 7);
  Eigen::VectorXd b(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d& w = points[i].world;
    M.row(i) << d[i].y() * w.x(), d[i].y() * w.y(), d[i].y() * w.z(), d[i].y(), -d[i].x() * w.x(),
        -d[i].x() * w.y(), -d[i].x() * w.z();
    b(i) = d[i].x();
  }
  const auto U = least_squares(M, b);
  if (!U) reject("the points lie in one plane (or a line): use coplanar calibration with the plane at z = 0");
  const Eigen::Vector3d u1 = U->head<3>(), u2 = U->tail<3>();
  const double ty2 = 1.0 / u2.squaredNorm();  // u2 != 0: U has full rank
  const size_t far = farthest_from_centre(d);
  double Ty = std::sqrt(ty2);
  {
    const Eigen::Vector3d& w = points[far].world;
    const double xc = (u1.dot(w) + (*U)[3]) * Ty;
    const double yc = u2.dot(w) * Ty + Ty;
    if (std::signbit(xc) != std::signbit(d[far].x()) || std::signbit(yc) != std::signbit(d[far].y())) Ty = -Ty;
  }
  // |u1| |Ty| = sx / sx_initial, since Xd was computed with the initial sx.
  const double sx_ratio = u1.norm() * std::abs(Ty);
  Eigen::Matrix3d R;
  R.row(0) = (u1 * Ty / sx_ratio).transpose();
  R.row(1) = (u2 * Ty).transpose();
  R.row(2) = R.row(0).cross(R.row(1));
  LinearStart start;
  start.R = nearest_rotation(R);
  start.sx = k.sx * sx_ratio;
  d = distorted_sensor(points, k, start.sx);
  const auto ftz = approximate_f_and_tz(points, d, start.R, Ty);
  if (!ftz) reject("the approximate f and Tz have no solution: the points are degenerate");
  if ((*ftz)[0] < 0) {
    reject("f comes out negative: the world points are mirrored with respect to the image (a left-handed world "
           "frame?)");
  }
  start.T = {(*U)[3] * Ty / sx_ratio, Ty, (*ftz)[1]};
  start.f = (*ftz)[0];
  return start;
}

// A Gaussian prior on the image centre, as residuals weight · (c - c0).
struct CentrePriorTerm {
  double cx0 = 0, cy0 = 0, weight = 0;
};

// One Levenberg–Marquardt stage over the parameters `free`; returns its iterations.
template <int N>
int optimise(const CalibrationPoints& points, const TsaiIntrinsics& constants, Params& p, const std::array<int, N>& free,
             const Params& scale_of, TsaiCost cost, int max_iterations, const Region& region,
             const CentrePriorTerm* prior = nullptr) {
  std::array<double, N> scale;
  for (int i = 0; i < N; ++i) scale[i] = scale_of[free[i]];
  using Functor = Residuals<N>;
  Functor functor(points, constants, p, free, scale, cost);
  functor.set_region(region);
  if (prior != nullptr) functor.set_centre_prior(prior->cx0, prior->cy0, prior->weight);
  ceres::TinySolverAutoDiffFunction<Functor, Eigen::Dynamic, N> function(functor);
  Eigen::Matrix<double, N, 1> x;
  for (int i = 0; i < N; ++i) x[i] = p[free[i]] / scale[i];
  ceres::TinySolver<decltype(function)> solver;
  solver.options.max_num_iterations = max_iterations;
  // The parameters are of order one: stop when a step changes them by 1e-12, the scaled
  // gradient vanishes, or a step lowers the cost by less than 1e-12 of the stage's
  // starting cost (TinySolver's test is absolute). Near a noisy optimum Gauss–Newton
  // converges only linearly along the flat f / Tz / centre valley: this halves the
  // iterations and leaves bench calib's errors the same to four digits.
  Eigen::VectorXd r0(functor.NumResiduals());
  functor(x.data(), r0.data());
  solver.options.parameter_tolerance = 1e-12;
  solver.options.gradient_tolerance = 1e-15;
  solver.options.function_tolerance = 1e-12 * r0.squaredNorm();
  solver.options.cost_threshold = 0;
  const auto& summary = solver.Solve(function, &x);
  for (int i = 0; i < N; ++i) p[free[i]] = x[i] * scale[i];
  return summary.iterations;
}


// The free fit's image centre: its offset from the initial centre, that offset's
// covariance from the points (px²), and the noise per residual in the cost's units.
struct CentreFit {
  Eigen::Vector2d offset;
  Eigen::Matrix2d covariance;
  double noise = 0;
};

CentreFit centre_fit(const CalibrationPoints& points, const TsaiIntrinsics& constants, const Params& p, bool coplanar,
                     TsaiCost cost) {
  std::vector<int> free = {kRx, kRy, kRz, kTx, kTy, kTz, kF, kKappa1, kCx, kCy};
  if (!coplanar) free.push_back(kSx);
  const int m = static_cast<int>(free.size());
  Eigen::VectorXd residuals;
  Eigen::MatrixXd full;
  residuals_and_jacobian(points, constants, p, residuals, full, cost);
  Eigen::MatrixXd J(full.rows(), m);
  for (int j = 0; j < m; ++j) J.col(j) = full.col(free[j]);
  const int dof = static_cast<int>(J.rows()) - m;
  CentreFit fit;
  fit.offset = {p[kCx] - constants.cx, p[kCy] - constants.cy};
  fit.noise = std::sqrt(residuals.squaredNorm() / std::max(dof, 1));
  // (JᵀJ)⁻¹'s centre block through an SVD of the column-scaled Jacobian: the f/Tz pair
  // of a board seen nearly face on is nearly dependent.
  const Eigen::VectorXd norms = J.colwise().norm().transpose().cwiseMax(std::numeric_limits<double>::min());
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(J * norms.cwiseInverse().asDiagonal(), Eigen::ComputeThinV);
  const Eigen::VectorXd& sv = svd.singularValues();
  constexpr int kCxColumn = 8;  // free[8] = kCx, free[9] = kCy
  Eigen::Matrix<double, 2, Eigen::Dynamic> V(2, m);
  for (int j = 0; j < m; ++j) {
    const double inv = sv[j] > 0 ? 1.0 / sv[j] : std::numeric_limits<double>::infinity();
    for (int r = 0; r < 2; ++r) V(r, j) = svd.matrixV()(kCxColumn + r, j) * inv / norms[kCxColumn + r];
  }
  fit.covariance = fit.noise * fit.noise * V * V.transpose();
  return fit;
}

// The variance τ² of a Gaussian prior on the centre that makes the free fit's offset z
// most likely, z ~ N(0, Σ + τ² I) with Σ its covariance from the points; 0 when the
// noise alone explains z. d log L / d τ² = ½ Σᵢ (wᵢ² - vᵢ) / vᵢ², vᵢ = λᵢ + τ², in Σ's
// eigenbasis; it is negative from τ² = |z|² on, so the root is bracketed.
double estimated_prior_variance(const Eigen::Vector2d& z, const Eigen::Matrix2d& covariance) {
  if (!z.allFinite() || !covariance.allFinite()) return 0;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eigen(covariance);
  const Eigen::Vector2d lambda = eigen.eigenvalues().cwiseMax(0);
  const Eigen::Vector2d w = eigen.eigenvectors().transpose() * z;
  auto slope = [&](double t) {
    double sum = 0;
    for (int i = 0; i < 2; ++i) {
      const double v = lambda[i] + t;
      sum += v > 0 ? (w[i] * w[i] - v) / (v * v) : (w[i] != 0 ? std::numeric_limits<double>::infinity() : 0.0);
    }
    return sum;
  };
  if (!(slope(0) > 0)) return 0;
  double lo = 0, hi = w.squaredNorm();
  // Bisection to a relative 1e-6 of τ², ample for a prior's weight.
  for (int i = 0; i < 60 && hi - lo > 1e-6 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (slope(mid) > 0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

bool is_coplanar(const CalibrationPoints& points) {
  return std::all_of(points.begin(), points.end(), [](const CalibrationPoint& p) { return p.world.z() == 0; });
}

void check_input(const CalibrationPoints& points, const TsaiIntrinsics& initial, const TsaiCalibrationOptions& options) {
  if (const Problems problems = options.validate(); !problems.empty()) {
    throw Error(ErrorCode::kInvalidArgument, "Tsai calibration options: " + problems.front().field + ": " +
                                                 problems.front().message);
  }
  if (const Problems problems = initial.validate(); !problems.empty()) {
    throw Error(ErrorCode::kInvalidArgument,
                "Tsai calibration: camera constants: " + problems.front().field + ": " + problems.front().message);
  }
  for (const CalibrationPoint& p : points) {
    if (!p.world.allFinite() || !p.pixel.allFinite()) reject("a point has a coordinate that is not a finite number");
  }
  const bool coplanar = is_coplanar(points);
  // Willson's minimum counts: 5 (coplanar) or 7 points for the linear stage, 11 for the
  // full optimisation.
  const size_t needed = options.stages == TsaiStages::kBasic ? (coplanar ? 5 : 7) : 11;
  if (points.size() < needed) {
    reject(fmt::format("{} points; {} calibration needs at least {}", points.size(),
                       coplanar ? "coplanar" : "non-coplanar", needed));
  }
}

// An ill-conditioned result without a camera: f is not determined by the points.
TsaiCalibration undetermined_result(size_t point_count, double tilt_deg, std::string reason) {
  TsaiCalibration result;
  result.report.point_count = static_cast<int>(point_count);
  result.report.coplanar = true;
  result.report.tilt_deg = tilt_deg;
  result.report.verdict = CalibrationVerdict::kIllConditioned;
  result.report.reason = std::move(reason);
  return result;
}

// The linear stage found no f: "parallel" only when the board is.
TsaiCalibration inseparable_result(size_t point_count, double tilt_deg, const TsaiCalibrationOptions& options) {
  const std::string why =
      tilt_deg < options.quality.min_tilt_deg
          ? fmt::format("the board is {:.2f}° from parallel to the image plane: f and Tz are inseparable", tilt_deg)
          : fmt::format("Tsai's linear stage finds no positive f for a board {:.1f}° from parallel to the image "
                        "plane: f and Tz are not separated",
                        tilt_deg);
  return undetermined_result(point_count, tilt_deg,
                             fmt::format("{} (tilt it by {:.0f}° or more, or calibrate the intrinsics from several "
                                         "views)",
                                         why, options.quality.weak_tilt_deg));
}

// The Levenberg–Marquardt stages from `camera`, a camera of the world shifted by
// `offset` (`shifted` are the points in that frame): all of them (f, Tz and κ1 first)
// after the linear stage, or only the last one of `options.stages` for a refinement.
// run() fits, choose() keeps the full stage's fit or the fixed centre's, result()
// checks and reports what is kept.
class StagedFit {
 public:
  StagedFit(const CalibrationPoints& points, const CalibrationPoints& shifted, const Eigen::Vector3d& offset,
            const TsaiCamera& camera, bool coplanar, const TsaiCalibrationOptions& options, bool every_stage)
      : points_(points),
        shifted_(shifted),
        offset_(offset),
        constants_(camera.intrinsics),
        coplanar_(coplanar),
        options_(options),
        every_stage_(every_stage),
        last_(options.stages),
        start_tilt_deg_(rad_to_deg(std::acos(std::clamp(std::abs(camera.R(2, 2)), 0.0, 1.0)))),
        region_(physical_region(points, constants_)),
        p_(params_from_camera(camera)) {
    // Units that make every parameter of order one for the optimiser.
    double max_rd2 = 0;
    for (const Eigen::Vector2d& d : distorted_sensor(points, constants_, constants_.sx)) {
      max_rd2 = std::max(max_rd2, d.squaredNorm());
    }
    const double distance = std::max(std::abs(camera.T.z()), camera.T.norm());
    scale_.fill(1.0);
    scale_[kTx] = scale_[kTy] = scale_[kTz] = distance > 0 ? distance : 1.0;
    scale_[kF] = constants_.f;
    scale_[kKappa1] = max_rd2 > 0 ? 1.0 / max_rd2 : 1.0;
    scale_[kCx] = std::max(1.0, static_cast<double>(std::max(constants_.width, constants_.height)));
    scale_[kCy] = scale_[kCx];
    // A linear start outside the region (f of a nearly orthographic view) starts at its edge.
    p_[kF] = std::clamp(p_[kF], region_.f_min * kEdgeFactor, region_.f_max / kEdgeFactor);
  }

  // The stages, the fixed-centre fit the full stage is compared with, and the full
  // stage again under the centre's prior.
  void run() {
    if (runs(TsaiStages::kBasic)) stage(p_, std::array<int, 3>{kTz, kF, kKappa1});
    if (runs(TsaiStages::kNoCentre)) no_centre_stage(p_);
    if (last_ == TsaiStages::kFull) {
      fixed_centre_ = p_;
      if (!every_stage_) {  // a refinement: the fixed-centre fit from the start
        (*fixed_centre_)[kCx] = constants_.cx;
        (*fixed_centre_)[kCy] = constants_.cy;
        no_centre_stage(*fixed_centre_);
      }
    }
    if (runs(TsaiStages::kFull)) full_stage(p_, nullptr);
    if (last_ == TsaiStages::kFull && options_.centre_prior != CentrePrior::kNone) {
      // A free fit at the region's edge says nothing about the centre: it is held.
      const bool free_collapsed = collapsed(p_);
      const CentreFit free_fit = centre_fit(shifted_, constants_, p_, coplanar_, options_.cost);
      centre_prior_px_ = options_.centre_prior == CentrePrior::kSigma ? options_.centre_prior_px
                         : free_collapsed ? 0.0
                                          : std::sqrt(estimated_prior_variance(free_fit.offset, free_fit.covariance));
      const CentrePriorTerm prior{constants_.cx, constants_.cy, free_fit.noise / centre_prior_px_};
      if (centre_prior_px_ > 0 && prior.weight > 0 && std::isfinite(prior.weight)) {
        // The prior's weight is the free fit's noise per residual over the prior's sigma:
        // the maximum a posteriori centre under Gaussian image noise. A free fit that ran
        // away starts the prior's stage from the fixed-centre one.
        if (free_collapsed) p_ = *fixed_centre_;
        full_stage(p_, &prior);
      } else {
        // The points explain none of the offset: the centre stays where it started.
        p_ = *fixed_centre_;
      }
    }
  }

  // The full stage's result unless it ran away or is worse conditioned than the fixed
  // centre's and not to be trusted.
  void choose() {
    estimated_.centre = last_ == TsaiStages::kFull;
    estimated_.sx = !coplanar_ && last_ != TsaiStages::kBasic;
    if (!fixed_centre_ || p_ == *fixed_centre_ || collapsed(*fixed_centre_)) return;
    bool centre_rejected = false;  // the fixed centre is kept although the points reject it
    if (collapsed(p_)) {
      fallback_ = fmt::format("the full stage ran to f = {:.4g} px, the edge of the physical region: kept the fit "
                              "with the centre fixed at its start",
                              p_[kF] / constants_.dpy);
    } else if (centre_at_edge(p_)) {
      fallback_ = fmt::format("the full stage ran the image centre to ({:.1f}, {:.1f}), the image's border: kept the "
                              "fit with the centre fixed at its start",
                              p_[kCx], p_[kCy]);
    } else {
      report_ = evaluate_calibration(camera_of(p_), points_, estimated_, options_.quality);
      // The fixed centre is an alternative only where the points do not reject it: its
      // cost exceeds the full stage's by no more than chi-square with two degrees of
      // freedom allows at 99.9 %, in units of the full stage's noise.
      constexpr double kCentreChiSquare = 13.8;
      const double noise2 = std::max(report_->noise_px * report_->noise_px, std::numeric_limits<double>::min());
      const bool centre_compatible =
          (fixed_centre_report().cost_image_px2 - report_->cost_image_px2) / noise2 <= kCentreChiSquare;
      // Willson's free centre (no prior) is kept unless it ran away. Otherwise an
      // ill-conditioned full stage gives way to a better-conditioned fixed centre that the
      // points do not reject, or that is itself to be trusted (then the reason says that
      // the points put the centre elsewhere).
      const CalibrationReport& fixed = fixed_centre_report();
      if (options_.centre_prior != CentrePrior::kNone && report_->verdict == CalibrationVerdict::kIllConditioned &&
          fixed.f_rel_uncertainty < report_->f_rel_uncertainty &&
          (centre_compatible || fixed.verdict != CalibrationVerdict::kIllConditioned)) {
        fallback_ = fmt::format("the full stage's f is determined only to {}: kept the fit with the centre fixed at "
                                "its start, better conditioned{}",
                                std::isfinite(report_->f_rel_uncertainty)
                                    ? fmt::format("±{:.1f}%", 100 * report_->f_rel_uncertainty)
                                    : std::string("nothing (singular Jacobian)"),
                                centre_compatible ? "" : " (the points put the centre elsewhere: f may be biased)");
        centre_rejected = !centre_compatible;
      }
    }
    if (fallback_.empty()) return;
    p_ = *fixed_centre_;
    estimated_.centre = false;
    report_ = fixed_centre_report();
    if (centre_rejected) {
      // The centre held where the points do not put it: f is as uncertain as a lens's
      // centre is, which a prior of that spread says.
      EstimatedParameters marginal = estimated_;
      marginal.centre = true;
      marginal.centre_prior_px = kLensCentreSpread * std::max(constants_.width, constants_.height);
      report_->f_rel_uncertainty =
          evaluate_calibration(camera_of(p_), points_, marginal, options_.quality).f_rel_uncertainty;
    }
  }

  // The camera kept and its report; a camera that ran to the region's edge or below the
  // board is refused.
  TsaiCalibration result() const {
    const TsaiCamera result_camera = camera_of(p_);
    if (collapsed(p_)) {
      // Along the flat f/Tz valley of a weakly tilted board the optimum can run off to
      // f -> 0 or f -> infinity (orthographic); elsewhere a collapse means the points are
      // wrong. Either way no such camera is returned.
      if (coplanar_ && start_tilt_deg_ < options_.quality.weak_tilt_deg) {
        return undetermined_result(
            points_.size(), start_tilt_deg_,
            fmt::format("the optimisation ran to f = {:.4g} px (the edge of the physical region: an orthographic or "
                        "collapsed camera) from a board {:.1f}° from parallel to the image plane: this view does not "
                        "determine f and Tz (tilt it by {:.0f}° or more, or calibrate the intrinsics from several "
                        "views)",
                        p_[kF] / constants_.dpy, start_tilt_deg_, options_.quality.weak_tilt_deg));
      }
      reject(fmt::format("the optimisation ended at f = {:.4g} px or with points behind the camera: the "
                         "correspondences are inconsistent",
                         p_[kF] / constants_.dpy));
    }
    if (coplanar_ && options_.camera_side == PlaneSide::kAbove && !(result_camera.centre().z() > 0)) {
      reject("the camera comes out below the board plane (z < 0): the board or the world points are mirrored "
             "(a left-handed world frame?)");
    }
    TsaiCalibration result;
    result.report = report_ ? *report_ : evaluate_calibration(result_camera, points_, estimated_, options_.quality);
    result.report.iterations = iterations_;
    result.report.centre_prior_px = centre_prior_px_;
    if (!std::isnan(centre_prior_px_)) result.report.centre_prior = centre_prior_name(options_.centre_prior);
    result.report.stage = estimated_.centre ? "full" : last_ == TsaiStages::kBasic ? "basic" : "no-centre";
    result.report.fallback = fallback_;
    judge_calibration(result.report, options_.quality);
    result.camera = result_camera;
    module_logger("pipeline")->debug("Tsai calibration: {} points, f {:.6g}, kappa1 {:.6g}, RMS {:.4f} px, {} ({})",
                                     points_.size(), result_camera.intrinsics.f, result_camera.intrinsics.kappa1,
                                     result.report.rms_px, verdict_name(result.report.verdict), result.report.reason);
    return result;
  }

 private:
  // A lens's centre lies within a few per cent of the image's size from its middle.
  static constexpr double kLensCentreSpread = 0.03;
  // A centre within this of the image's border ran to the region's edge.
  static constexpr double kCentreEdgePx = 0.5;

  bool runs(TsaiStages stage) const { return last_ == stage || (every_stage_ && last_ > stage); }

  template <size_t N>
  void stage(Params& q, const std::array<int, N>& free, const CentrePriorTerm* prior = nullptr) {
    iterations_ += optimise<static_cast<int>(N)>(shifted_, constants_, q, free, scale_, options_.cost,
                                                 options_.max_iterations, region_, prior);
  }
  void no_centre_stage(Params& q) {
    if (coplanar_) {
      stage(q, std::array<int, 8>{kRx, kRy, kRz, kTx, kTy, kTz, kF, kKappa1});
    } else {
      stage(q, std::array<int, 9>{kRx, kRy, kRz, kTx, kTy, kTz, kF, kKappa1, kSx});
    }
  }
  void full_stage(Params& q, const CentrePriorTerm* prior) {
    if (coplanar_) {
      stage(q, std::array<int, 10>{kRx, kRy, kRz, kTx, kTy, kTz, kF, kKappa1, kCx, kCy}, prior);
    } else {
      stage(q, std::array<int, 11>{kRx, kRy, kRz, kTx, kTy, kTz, kF, kKappa1, kSx, kCx, kCy}, prior);
    }
  }

  // The camera of parameters q in the caller's world frame.
  TsaiCamera camera_of(const Params& q) const {
    TsaiCamera c = camera_from_params(q, constants_);
    c.T -= c.R * offset_;  // x_c = R (x_w - o) + T'
    return c;
  }
  // Whether q ran to the region's edge or put a point behind the camera.
  bool collapsed(const Params& q) const {
    if (!(q[kF] > region_.f_min * kEdgeFactor && q[kF] < region_.f_max / kEdgeFactor)) return true;
    const TsaiCamera c = camera_of(q);
    return std::any_of(points_.begin(), points_.end(), [&](const CalibrationPoint& point) {
      return !((c.R * point.world + c.T).z() > 0);
    });
  }
  bool centre_at_edge(const Params& q) const {
    return q[kCx] < region_.cx_min + kCentreEdgePx || q[kCx] > region_.cx_max - kCentreEdgePx ||
           q[kCy] < region_.cy_min + kCentreEdgePx || q[kCy] > region_.cy_max - kCentreEdgePx;
  }
  const CalibrationReport& fixed_centre_report() {
    if (!fixed_report_) {
      EstimatedParameters fixed = estimated_;
      fixed.centre = false;
      fixed_report_ = evaluate_calibration(camera_of(*fixed_centre_), points_, fixed, options_.quality);
    }
    return *fixed_report_;
  }

  const CalibrationPoints& points_;
  const CalibrationPoints& shifted_;
  const Eigen::Vector3d offset_;
  const TsaiIntrinsics& constants_;
  const bool coplanar_;
  const TsaiCalibrationOptions& options_;
  const bool every_stage_;
  const TsaiStages last_;
  const double start_tilt_deg_;
  const Region region_;
  Params p_;
  Params scale_{};
  int iterations_ = 0;
  std::optional<Params> fixed_centre_;
  double centre_prior_px_ = NAN;
  EstimatedParameters estimated_;
  std::string fallback_;
  std::optional<CalibrationReport> report_;
  std::optional<CalibrationReport> fixed_report_;
};

TsaiCalibration optimise_stages(const CalibrationPoints& points, const CalibrationPoints& shifted,
                                const Eigen::Vector3d& offset, const TsaiCamera& camera, bool coplanar,
                                const TsaiCalibrationOptions& options, bool every_stage) {
  StagedFit fit(points, shifted, offset, camera, coplanar, options, every_stage);
  fit.run();
  fit.choose();
  return fit.result();
}

// f's delete-a-group jackknife (Efron 1982): the calibration again without each row of
// the grid, then without each column. A model error the residuals do not show (it is
// absorbed by f, Tz and the centre) moves f when part of the board is left out, as
// noise does; the Jacobian sees only the noise. The report's f uncertainty is the larger.
void jackknife_f(const CalibrationPoints& points, const TsaiIntrinsics& initial, const TsaiCalibrationOptions& options,
                 TsaiCalibration& result) {
  TsaiCalibrationOptions inner = options;
  inner.jackknife = false;
  const double f = result.camera->intrinsics.f;
  double worst = 0;
  for (int axis = 0; axis < 2; ++axis) {
    std::vector<double> keys;
    for (const CalibrationPoint& p : points) keys.push_back(p.world[axis]);
    std::sort(keys.begin(), keys.end());
    // Grid lines: coordinates equal to a relative 1e-9 of the board's extent.
    const double tolerance = 1e-9 * std::max(1.0, std::abs(keys.back() - keys.front()));
    keys.erase(std::unique(keys.begin(), keys.end(), [&](double a, double b) { return b - a <= tolerance; }),
               keys.end());
    constexpr size_t kMinGroups = 4, kMaxGroups = 30;  // a grid's rows; scattered points are not grouped
    if (keys.size() < kMinGroups || keys.size() > kMaxGroups) continue;
    std::vector<double> fs;
    for (double key : keys) {
      CalibrationPoints rest;
      for (const CalibrationPoint& p : points) {
        if (std::abs(p.world[axis] - key) > tolerance) rest.push_back(p);
      }
      // A part of the board without which f is undetermined leaves f undetermined.
      double f_without = std::numeric_limits<double>::infinity();
      try {
        const TsaiCalibration c = calibrate_tsai(rest, initial, inner);
        if (c.camera) f_without = c.camera->intrinsics.f;
      } catch (const Error&) {
      }
      fs.push_back(f_without);
    }
    if (!std::all_of(fs.begin(), fs.end(), [](double v) { return std::isfinite(v); })) {
      worst = std::numeric_limits<double>::infinity();
      break;
    }
    const double g = static_cast<double>(fs.size());
    double mean = 0;
    for (double v : fs) mean += v / g;
    double sum2 = 0;
    for (double v : fs) sum2 += (v - mean) * (v - mean);
    worst = std::max(worst, std::sqrt((g - 1) / g * sum2) / f);
  }
  result.report.f_jackknife_rel = worst;
  if (!(worst <= result.report.f_rel_uncertainty)) {
    result.report.f_rel_uncertainty = worst;
    judge_calibration(result.report, options.quality);
  }
}

}  // namespace

std::string_view centre_prior_name(CentrePrior prior) {
  switch (prior) {
    case CentrePrior::kNone: return "none";
    case CentrePrior::kSigma: return "sigma";
    case CentrePrior::kEstimated: return "estimated";
  }
  return "none";
}

std::optional<CentrePrior> centre_prior_from_name(std::string_view name) {
  for (CentrePrior prior : {CentrePrior::kNone, CentrePrior::kSigma, CentrePrior::kEstimated}) {
    if (centre_prior_name(prior) == name) return prior;
  }
  return std::nullopt;
}

Problems TsaiCalibrationOptions::validate() const {
  Problems problems;
  if (max_iterations < 1) problems.push_back({"max_iterations", "must be at least 1"});
  if (centre_prior == CentrePrior::kSigma) {
    if (!(centre_prior_px > 0 && std::isfinite(centre_prior_px))) {
      problems.push_back({"centre_prior_px", "must be a positive sigma in pixels"});
    } else if (stages != TsaiStages::kFull) {
      problems.push_back({"centre_prior", "the centre's prior follows the full stage (stages = full)"});
    }
  } else if (centre_prior_px != 0) {
    problems.push_back({"centre_prior_px", "applies only with centre_prior = sigma"});
  }
  append_problems(problems, "quality", quality.validate());
  return problems;
}

TsaiCalibration calibrate_tsai(const CalibrationPoints& points, const TsaiIntrinsics& initial,
                               const TsaiCalibrationOptions& options) {
  check_input(points, initial, options);
  const bool coplanar = is_coplanar(points);

  // Tsai's linear stage divides by Ty, the y of the world origin in camera coordinates,
  // and fails when the origin images near the image's x axis, as the board's centre dot
  // does when the camera looks at it. Calibrate with the origin moved to the point that
  // images farthest from that axis (in the board plane for coplanar data), then move it back.
  const std::vector<Eigen::Vector2d> d0 = distorted_sensor(points, initial, initial.sx);
  size_t anchor = 0;
  for (size_t i = 1; i < points.size(); ++i) {
    if (std::abs(d0[i].y()) > std::abs(d0[anchor].y())) anchor = i;
  }
  const Eigen::Vector3d offset = points[anchor].world;
  CalibrationPoints shifted = points;
  for (CalibrationPoint& p : shifted) p.world -= offset;

  LinearStart start;
  if (coplanar) {
    auto linear = coplanar_start(shifted, initial, options);
    if (const auto* inseparable = std::get_if<Inseparable>(&linear)) {
      return inseparable_result(points.size(), inseparable->tilt_deg, options);
    }
    start = std::get<LinearStart>(linear);
  } else {
    start = noncoplanar_start(shifted, initial);
  }

  TsaiCamera camera;
  camera.intrinsics = initial;
  camera.intrinsics.f = start.f;
  camera.intrinsics.kappa1 = 0;
  camera.intrinsics.sx = start.sx;
  camera.R = start.R;
  camera.T = start.T;
  TsaiCalibration result = optimise_stages(points, shifted, offset, camera, coplanar, options, /*every_stage=*/true);
  if (result.camera && options.jackknife) jackknife_f(points, initial, options, result);
  return result;
}

TsaiCalibration refine_tsai(const CalibrationPoints& points, const TsaiCamera& start,
                            const TsaiCalibrationOptions& options) {
  check_input(points, start.intrinsics, options);
  const bool coplanar = is_coplanar(points);
  return optimise_stages(points, points, Eigen::Vector3d::Zero(), start, coplanar, options, /*every_stage=*/false);
}

}  // namespace omnilux
