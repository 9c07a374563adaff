#include "pipeline/calibration/calibration_report.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <tuple>

#include <Eigen/SVD>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "pipeline/calibration/tsai_residuals.h"

namespace omnilux {
namespace {

using tsai_detail::kParamCount;
using tsai_detail::Params;

constexpr double kInfinity = std::numeric_limits<double>::infinity();

double rad_to_deg(double rad) { return rad * 180.0 / std::numbers::pi; }

}  // namespace

double residual_correlation(const CalibrationPoints& points, const std::vector<Eigen::Vector2d>& residuals) {
  const size_t n = points.size();
  double cross = 0, norm_a = 0, norm_b = 0;
  for (size_t i = 0; i < n; ++i) {
    double nearest2 = kInfinity;
    for (size_t j = 0; j < n; ++j) {
      if (j != i) nearest2 = std::min(nearest2, (points[j].world - points[i].world).squaredNorm());
    }
    // The grid's neighbours: within half a spacing more than the nearest (diagonals excluded).
    constexpr double kNeighbourFactor2 = 1.5 * 1.5;
    for (size_t j = i + 1; j < n; ++j) {
      if ((points[j].world - points[i].world).squaredNorm() > kNeighbourFactor2 * nearest2) continue;
      cross += residuals[i].dot(residuals[j]);
      norm_a += residuals[i].squaredNorm();
      norm_b += residuals[j].squaredNorm();
    }
  }
  return norm_a > 0 && norm_b > 0 ? cross / std::sqrt(norm_a * norm_b) : 0.0;
}

Problems CalibrationQualityOptions::validate() const {
  Problems problems;
  if (!(min_tilt_deg >= 0 && min_tilt_deg < 90)) problems.push_back({"min_tilt_deg", "must be in [0, 90)"});
  if (!(weak_tilt_deg >= min_tilt_deg && weak_tilt_deg < 90)) {
    problems.push_back({"weak_tilt_deg", "must be in [min_tilt_deg, 90)"});
  }
  if (!(weak_f_rel_uncertainty > 0)) problems.push_back({"weak_f_rel_uncertainty", "must be positive"});
  if (!(ill_f_rel_uncertainty >= weak_f_rel_uncertainty)) {
    problems.push_back({"ill_f_rel_uncertainty", "must be at least weak_f_rel_uncertainty"});
  }
  if (!(noise_floor_px >= 0)) problems.push_back({"noise_floor_px", "must not be negative"});
  if (!(max_residual_correlation >= 0 && max_residual_correlation < 1)) {
    problems.push_back({"max_residual_correlation", "must be in [0, 1)"});
  }
  if (!(weak_rms_px > 0)) problems.push_back({"weak_rms_px", "must be positive"});
  if (!(ill_rms_px >= weak_rms_px)) problems.push_back({"ill_rms_px", "must be at least weak_rms_px"});
  if (weak_point_count < 0) problems.push_back({"weak_point_count", "must not be negative"});
  return problems;
}

std::string_view verdict_name(CalibrationVerdict verdict) {
  switch (verdict) {
    case CalibrationVerdict::kOk: return "ok";
    case CalibrationVerdict::kWeak: return "weak";
    case CalibrationVerdict::kIllConditioned: return "ill-conditioned";
  }
  return "?";
}

double tsai_cost(const TsaiCamera& camera, const CalibrationPoints& points, TsaiCost cost) {
  const Params p = tsai_detail::params_from_camera(camera);
  const tsai_detail::Residuals<0> functor(points, camera.intrinsics, p, {}, {}, cost);
  Eigen::VectorXd r(functor.NumResiduals());
  functor(static_cast<const double*>(nullptr), r.data());
  return r.squaredNorm();
}

namespace {

// Image plane, object space and Weng's NCE, as in Willson's cal_eval.c.
void measure_errors(const TsaiCamera& camera, const CalibrationPoints& points, CalibrationReport& report) {
  const TsaiIntrinsics& k = camera.intrinsics;
  const int n = static_cast<int>(points.size());
  double sum_px = 0, sum_px2 = 0, sum_obj2 = 0, sum_nce = 0, sum_nce2 = 0;
  const double fu = k.sx * k.f / k.dpx, fv = k.f / k.dpy;
  const double nce_scale = (1.0 / (fu * fu) + 1.0 / (fv * fv)) / 12.0;
  for (const CalibrationPoint& point : points) {
    const Eigen::Vector2d residual = camera.project(point.world) - point.pixel;
    report.residuals_px.push_back(residual);
    const double e = residual.norm();
    sum_px += e;
    sum_px2 += e * e;
    report.max_px = std::max(report.max_px, e);

    const Eigen::Vector3d c = camera.R * point.world + camera.T;
    const Eigen::Vector2d u = undistort_sensor(camera.sensor_from_pixel(point.pixel), k.kappa1);
    const Eigen::Vector3d sight(u.x(), u.y(), k.f);
    const double t = c.dot(sight) / sight.squaredNorm();  // |sight| >= f > 0
    const double obj = (c - t * sight).norm();
    report.object_errors.push_back(obj);
    sum_obj2 += obj * obj;
    report.object_max = std::max(report.object_max, obj);

    const Eigen::Vector2d estimate = c.z() * u / k.f;
    const double nce2 = (estimate - c.head<2>()).squaredNorm() / (c.z() * c.z() * nce_scale);
    sum_nce += std::sqrt(nce2);
    sum_nce2 += nce2;
  }
  if (n > 0) {
    report.rms_px = std::sqrt(sum_px2 / n);
    report.mean_px = sum_px / n;
    report.object_rms = std::sqrt(sum_obj2 / n);
    report.nce_mean = sum_nce / n;
    report.nce_stddev = n > 1 ? std::sqrt(std::max(0.0, (sum_nce2 - sum_nce * sum_nce / n) / (n - 1))) : 0.0;
  }
  report.cost_image_px2 = sum_px2;
}

// One sigma per column of J for residuals of noise `sigma`: sigma² (JᵀJ)⁻¹'s diagonal,
// through an SVD of the column-scaled Jacobian so that the ill-conditioned f/Tz pair
// shows as a tiny singular value rather than as rounding noise. Infinite where the
// columns are dependent.
Eigen::VectorXd parameter_sigmas(const Eigen::MatrixXd& J, double sigma) {
  const Eigen::Index m = J.cols();
  Eigen::VectorXd sigmas = Eigen::VectorXd::Constant(m, kInfinity);
  const Eigen::VectorXd scale = J.colwise().norm().transpose();
  if ((scale.array() == 0).any()) return sigmas;
  const Eigen::MatrixXd Js = J * scale.cwiseInverse().asDiagonal();
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Js, Eigen::ComputeThinV);
  const Eigen::VectorXd& s = svd.singularValues();
  // Columns have unit norm, so the largest singular value is O(1): below this
  // ratio the parameters are numerically dependent.
  constexpr double kRankTolerance = 1e-12;
  if (s(m - 1) <= kRankTolerance * s(0)) return sigmas;
  const Eigen::MatrixXd V = svd.matrixV() * s.cwiseInverse().asDiagonal();
  for (Eigen::Index j = 0; j < m; ++j) sigmas[j] = sigma * V.row(j).norm() / scale[j];
  return sigmas;
}

// The residual noise, its correlation between neighbours, and the uncertainties of the
// estimated parameters (covariance over them, inflated by the correlation).
void measure_uncertainty(const TsaiCamera& camera, const CalibrationPoints& points,
                         const EstimatedParameters& estimated, const CalibrationQualityOptions& options,
                         CalibrationReport& report) {
  const TsaiIntrinsics& k = camera.intrinsics;
  std::vector<int> free = {tsai_detail::kRx, tsai_detail::kRy,  tsai_detail::kRz, tsai_detail::kTx,
                           tsai_detail::kTy, tsai_detail::kTz, tsai_detail::kF,  tsai_detail::kKappa1};
  if (estimated.centre) {
    free.push_back(tsai_detail::kCx);
    free.push_back(tsai_detail::kCy);
  }
  if (estimated.sx) free.push_back(tsai_detail::kSx);
  const int m = static_cast<int>(free.size());
  Eigen::VectorXd residuals;
  Eigen::MatrixXd full_jacobian;
  tsai_detail::residuals_and_jacobian(points, k, tsai_detail::params_from_camera(camera), residuals, full_jacobian);
  Eigen::MatrixXd J(full_jacobian.rows(), m);
  for (int j = 0; j < m; ++j) J.col(j) = full_jacobian.col(free[j]);
  const int dof = 2 * static_cast<int>(points.size()) - m;
  report.noise_px = dof > 0 ? std::sqrt(residuals.squaredNorm() / dof) : kInfinity;
  // Residuals a smooth model error leaves (distortion beyond κ1, a board not quite flat)
  // are correlated between neighbouring dots, so they carry fewer independent
  // measurements than their count: the uncertainty grows by (1 + ρ) / (1 - ρ), the
  // factor of a separable first-order autoregressive field on the grid's two axes.
  report.residual_correlation = std::clamp(residual_correlation(points, report.residuals_px), 0.0,
                                           options.max_residual_correlation);
  const double rho = report.residual_correlation;
  // The correlation is the residuals' own: residuals under the noise floor (rounding)
  // carry none worth inflating.
  const double sigma = std::max(report.noise_px * (1 + rho) / (1 - rho), options.noise_floor_px);
  if (estimated.centre && estimated.centre_prior_px > 0) {
    // Prior rows: JᵀJ / sigma² gains 1 / sigma_c² on the centre's diagonal.
    const Eigen::Index rows = J.rows();
    J.conservativeResize(rows + 2, Eigen::NoChange);
    J.bottomRows(2).setZero();
    for (int j = 0; j < m; ++j) {
      if (free[j] == tsai_detail::kCx) J(rows, j) = sigma / estimated.centre_prior_px;
      if (free[j] == tsai_detail::kCy) J(rows + 1, j) = sigma / estimated.centre_prior_px;
    }
  }
  const Eigen::VectorXd sigmas = dof > 0 ? parameter_sigmas(J, sigma) : Eigen::VectorXd::Constant(m, kInfinity);
  auto sigma_of = [&](int param) {
    for (int j = 0; j < m; ++j) {
      if (free[j] == param) return sigmas[j];
    }
    return 0.0;
  };
  report.f_rel_uncertainty = sigma_of(tsai_detail::kF) / k.f;
  report.kappa1_sigma = sigma_of(tsai_detail::kKappa1);
  report.cx_sigma_px = sigma_of(tsai_detail::kCx);
  report.cy_sigma_px = sigma_of(tsai_detail::kCy);
  report.tz_rel_uncertainty = sigma_of(tsai_detail::kTz) / std::abs(camera.T.z());
}

}  // namespace

CalibrationReport evaluate_calibration(const TsaiCamera& camera, const CalibrationPoints& points,
                                       const EstimatedParameters& estimated, const CalibrationQualityOptions& options) {
  CalibrationReport report;
  report.point_count = static_cast<int>(points.size());
  report.coplanar = std::all_of(points.begin(), points.end(), [](const CalibrationPoint& p) { return p.world.z() == 0; });
  measure_errors(camera, points, report);
  report.tilt_deg = rad_to_deg(std::acos(std::clamp(std::abs(camera.R(2, 2)), 0.0, 1.0)));
  report.cost_sensor = tsai_cost(camera, points, TsaiCost::kUndistortedSensor);
  measure_uncertainty(camera, points, estimated, options, report);
  report.centre_estimated = estimated.centre;
  judge_calibration(report, options);
  return report;
}

void VerdictFindings::add_f_uncertainty(double f_rel, const CalibrationQualityOptions& options,
                                        std::string_view what) {
  if (!(f_rel <= options.ill_f_rel_uncertainty)) {
    ill.push_back(std::isfinite(f_rel) ? fmt::format("f is determined only to ±{:.1f}%", 100 * f_rel)
                                       : fmt::format("f is not determined by {} (singular Jacobian)", what));
  } else if (f_rel > options.weak_f_rel_uncertainty) {
    weak.push_back(fmt::format("f is determined only to ±{:.2f}%", 100 * f_rel));
  }
}

void VerdictFindings::add_rms(double rms_px, const CalibrationQualityOptions& options) {
  if (rms_px > options.ill_rms_px) {
    ill.push_back(fmt::format("the model does not fit the points (RMS {:.2f} px): are the correspondences right "
                              "and in order?",
                              rms_px));
  } else if (rms_px > options.weak_rms_px) {
    weak.push_back(fmt::format("reprojection RMS {:.2f} px", rms_px));
  }
}

std::pair<CalibrationVerdict, std::string> VerdictFindings::decide(std::string ok_reason) const {
  auto join = [](const std::vector<std::string>& parts) {
    std::string out;
    for (const std::string& part : parts) out += (out.empty() ? "" : "; ") + part;
    return out;
  };
  if (!ill.empty()) {
    return {CalibrationVerdict::kIllConditioned, join(ill) + (weak.empty() ? "" : "; also " + join(weak))};
  }
  if (!weak.empty()) return {CalibrationVerdict::kWeak, join(weak)};
  return {CalibrationVerdict::kOk, std::move(ok_reason)};
}

void judge_calibration(CalibrationReport& report, const CalibrationQualityOptions& options) {
  VerdictFindings findings;
  if (report.coplanar && report.tilt_deg < options.min_tilt_deg) {
    findings.ill.push_back(fmt::format(
        "the board is {:.2f}° from parallel to the image plane: f and Tz are inseparable", report.tilt_deg));
  } else if (report.coplanar && report.tilt_deg < options.weak_tilt_deg) {
    findings.weak.push_back(fmt::format("the board is only {:.1f}° from parallel to the image plane ({:.0f}° or more "
                                        "separates f from Tz well)",
                                        report.tilt_deg, options.weak_tilt_deg));
  }
  findings.add_f_uncertainty(report.f_rel_uncertainty, options, "these points");
  findings.add_rms(report.rms_px, options);
  if (report.point_count < options.weak_point_count) {
    findings.weak.push_back(fmt::format("only {} points", report.point_count));
  }
  std::tie(report.verdict, report.reason) =
      findings.decide(fmt::format("RMS {:.3f} px, f to ±{:.3f}%, board tilted {:.1f}°", report.rms_px,
                                  100 * report.f_rel_uncertainty, report.tilt_deg));
  if (!report.fallback.empty()) report.reason += "; " + report.fallback;
}

nlohmann::json calibration_report_to_json(const CalibrationReport& report) {
  // JSON has no infinity: an undetermined uncertainty is null.
  auto number = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  nlohmann::json j;
  j["rms_px"] = number(report.rms_px);
  j["verdict"] = verdict_name(report.verdict);
  j["reason"] = report.reason;
  nlohmann::json r;
  r["point_count"] = report.point_count;
  r["coplanar"] = report.coplanar;
  r["mean_px"] = number(report.mean_px);
  r["max_px"] = number(report.max_px);
  r["object_space_rms"] = number(report.object_rms);
  r["object_space_max"] = number(report.object_max);
  r["normalized_calibration_error"] = {{"mean", number(report.nce_mean)}, {"stddev", number(report.nce_stddev)}};
  if (report.coplanar) r["tilt_deg"] = number(report.tilt_deg);
  r["noise_px"] = number(report.noise_px);
  r["residual_correlation"] = number(report.residual_correlation);
  r["f_rel_uncertainty"] = number(report.f_rel_uncertainty);
  r["f_jackknife_rel"] = number(report.f_jackknife_rel);
  r["tz_rel_uncertainty"] = number(report.tz_rel_uncertainty);
  r["kappa1_sigma"] = number(report.kappa1_sigma);
  r["cx_sigma_px"] = number(report.cx_sigma_px);
  r["cy_sigma_px"] = number(report.cy_sigma_px);
  r["cost_image_px2"] = number(report.cost_image_px2);
  r["cost_undistorted_sensor"] = number(report.cost_sensor);
  r["iterations"] = report.iterations;
  r["centre_estimated"] = report.centre_estimated;
  if (!report.centre_prior.empty()) r["centre_prior"] = report.centre_prior;
  if (!report.stage.empty()) r["stage"] = report.stage;
  if (!report.fallback.empty()) r["fallback"] = report.fallback;
  if (!std::isnan(report.centre_prior_px)) r["centre_prior_px"] = report.centre_prior_px;
  nlohmann::json residuals = nlohmann::json::array();
  for (size_t i = 0; i < report.residuals_px.size(); ++i) {
    residuals.push_back({report.residuals_px[i].x(), report.residuals_px[i].y(), report.object_errors[i]});
  }
  r["residuals"] = residuals;  // per point: [dx_px, dy_px, object-space error]
  j["report"] = r;
  return j;
}

}  // namespace omnilux
