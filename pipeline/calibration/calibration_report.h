// How good a Tsai calibration is: reprojection and object-space errors, Weng's
// normalised calibration error, the conditioning of f, and a verdict.
#pragma once

#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>

#include "core/problem.h"
#include "pipeline/calibration/calibration_point.h"
#include "pipeline/calibration/tsai_camera.h"

namespace omnilux {

// The space a calibration's least-squares cost is measured in.
enum class TsaiCost {
  kImagePixels,        // distorted frame-buffer pixels, where the dots are measured
  kUndistortedSensor,  // Willson's release: undistorted sensor plane, sensor units
};

// Sum of squared residuals of `camera` on `points` in the given space.
double tsai_cost(const TsaiCamera& camera, const CalibrationPoints& points, TsaiCost cost);

enum class CalibrationVerdict {
  kOk,
  kWeak,            // usable, but one of the thresholds below is not met
  kIllConditioned,  // not to be trusted: f is not determined, or the model does not fit
};
std::string_view verdict_name(CalibrationVerdict verdict);  // "ok", "weak", "ill-conditioned"

// Thresholds of the verdict.
struct CalibrationQualityOptions {
  double min_tilt_deg = 1.0;    // coplanar: below this f and Tz are inseparable
  double weak_tilt_deg = 30.0;  // coplanar: Willson's FAQ recommends 30° or more
  double ill_f_rel_uncertainty = 0.1;
  double weak_f_rel_uncertainty = 0.01;
  // f's uncertainty is propagated from max(residual noise, this): noise-free points
  // must not make an ill-posed geometry look certain.
  double noise_floor_px = 0.05;
  // The residuals' correlation between neighbouring points is clamped to this before it
  // inflates the uncertainties: beyond it the residuals are a smooth field that the
  // points no longer average at all.
  double max_residual_correlation = 0.9;
  double weak_rms_px = 1.0;
  double ill_rms_px = 5.0;  // the model does not fit: correspondences wrong or out of order
  int weak_point_count = 11;  // Willson: the full optimisation needs at least 11 points

  bool operator==(const CalibrationQualityOptions&) const = default;
  Problems validate() const;
};

// Which intrinsic parameters the calibration estimated (pose, f and κ1 always).
struct EstimatedParameters {
  bool centre = true;
  bool sx = false;
  // The centre (when estimated) known to this sigma (px) beforehand: its uncertainty
  // then enters f's as a prior's would; 0: from the points alone.
  double centre_prior_px = 0;
};

struct CalibrationReport {
  int point_count = 0;
  bool coplanar = true;
  double rms_px = 0, mean_px = 0, max_px = 0;  // distorted image plane
  double object_rms = 0, object_max = 0;       // closest approach of rays to points, world units
  double nce_mean = 0, nce_stddev = 0;         // Weng et al. 1992, as in Willson's release
  double tilt_deg = 0;  // angle between the board and the image plane (coplanar data)
  double noise_px = 0;  // residual noise per coordinate, sqrt(cost / (2n - parameters))
  // Of the residuals of neighbouring points (residual_correlation), clamped to [0,
  // max_residual_correlation]; it inflates the uncertainties.
  double residual_correlation = 0;
  double f_rel_uncertainty = 0;  // one sigma: from the Jacobian at the optimum, or the jackknife's if larger
  double f_jackknife_rel = NAN;  // the delete-a-row jackknife's (TsaiCalibrationOptions::jackknife)
  double kappa1_sigma = 0, cx_sigma_px = 0, cy_sigma_px = 0, tz_rel_uncertainty = 0;
  double cost_image_px2 = 0;  // the two costs of tsai_cost, at this camera
  double cost_sensor = 0;
  int iterations = 0;  // of the optimiser, when the report comes from a calibration
  bool centre_estimated = true;  // see EstimatedParameters
  // The full stage's prior on the image centre (TsaiCalibrationOptions::centre_prior):
  // its name ("sigma", "estimated"; empty without one) and sigma, NaN without one; an
  // estimated sigma of 0 held the centre at its start.
  std::string centre_prior;
  double centre_prior_px = NAN;
  // The stage whose solution this is ("basic", "no-centre", "full"), and, when the full
  // stage was asked for but its solution ran away or was worse conditioned than the
  // fixed-centre fit's, why that one was kept.
  std::string stage;
  std::string fallback;
  std::vector<Eigen::Vector2d> residuals_px;  // projected minus measured, per point
  std::vector<double> object_errors;          // per point, world units
  CalibrationVerdict verdict = CalibrationVerdict::kOk;
  std::string reason;  // what decided the verdict
};

// The correlation of the residual vectors of neighbouring points (each point's nearest
// in the world, and any as near within a factor 1.5): near 0 for image noise, towards 1
// for a smooth model error.
double residual_correlation(const CalibrationPoints& points, const std::vector<Eigen::Vector2d>& residuals);

// Everything but `iterations`, from the camera and the points it was calibrated on.
CalibrationReport evaluate_calibration(const TsaiCamera& camera, const CalibrationPoints& points,
                                       const EstimatedParameters& estimated,
                                       const CalibrationQualityOptions& options = {});

// The verdict and its reason from the report's tilt, f uncertainty, RMS and point count
// (the worst finding decides, every finding is named; a fallback is appended). Again
// after anything changes them.
void judge_calibration(CalibrationReport& report, const CalibrationQualityOptions& options);

// The findings a verdict is made of, shared by the single- and multi-view calibrations.
struct VerdictFindings {
  std::vector<std::string> ill, weak;
  // `what` the Jacobian is of, for an undetermined f: "these points", "these views".
  void add_f_uncertainty(double f_rel, const CalibrationQualityOptions& options, std::string_view what);
  void add_rms(double rms_px, const CalibrationQualityOptions& options);
  // The worst finding's verdict, and the reason naming every one; `ok_reason` without any.
  std::pair<CalibrationVerdict, std::string> decide(std::string ok_reason) const;
};

// The report's keys: rms_px and verdict at the top, the rest beside them.
nlohmann::json calibration_report_to_json(const CalibrationReport& report);

}  // namespace omnilux
