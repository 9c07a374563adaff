// Tsai's calibration (Tsai 1987), coplanar and non-coplanar, as in Willson's reference
// implementation: the linear solution for the rotation/translation ratios, the sign of
// Ty, R, an approximate f and Tz, Levenberg–Marquardt on f, Tz and κ1, then on every
// parameter, and last on the image centre too; then, by default, on all of them again
// with the centre held by a prior whose sigma the points estimate (CentrePrior).
#pragma once

#include <optional>
#include <string_view>

#include "core/problem.h"
#include "pipeline/calibration/calibration_point.h"
#include "pipeline/calibration/calibration_report.h"
#include "pipeline/calibration/tsai_camera.h"

namespace omnilux {

enum class TsaiStages {
  kBasic,     // Tsai's algorithm: the linear stage, then f, Tz and κ1
  kNoCentre,  // then every parameter but the image centre (sx too for 3D targets)
  kFull,      // then the image centre as well (Willson's *_fo programs)
};

// Which side of a coplanar target's plane the camera may be on. Coplanar points cannot
// tell a mirrored (left-handed) world frame from a camera on the plane's far side.
enum class PlaneSide {
  kAny,    // either (Willson's data has the camera at z < 0)
  kAbove,  // z > 0: omnilux's board frame, z up from the table; otherwise the board is mirrored
};

// The image centre in the full stage: a Gaussian prior around the initial centre, under
// which the fit is the maximum a posteriori one. The points place the centre where they
// determine it, the prior where they do not. The report's uncertainties are the
// points' alone, without the prior.
enum class CentrePrior {
  kNone,       // a free centre: Willson's full optimisation
  kSigma,      // a prior of sigma centre_prior_px
  // A prior whose sigma the points estimate (empirical Bayes): the sigma that makes the
  // free fit's centre offset most likely, given that offset's covariance. A centre the
  // points determine well keeps its offset; one they do not is held near its start,
  // which is then Tsai's coplanar calibration, whose centre is a constant.
  kEstimated,
};

// "none", "sigma", "estimated"; and back (nullopt for another word).
std::string_view centre_prior_name(CentrePrior prior);
std::optional<CentrePrior> centre_prior_from_name(std::string_view name);

struct TsaiCalibrationOptions {
  TsaiStages stages = TsaiStages::kFull;
  // The space of the least-squares cost. Pixels (the default) is where the dots are
  // measured, so it is the maximum-likelihood fit under image noise; Willson's release
  // minimises in the undistorted sensor plane, which avoids the cubic.
  TsaiCost cost = TsaiCost::kImagePixels;
  int max_iterations = 200;  // per Levenberg–Marquardt stage
  // How the full stage holds the image centre near its start (kFull only). One view of
  // a board determines the centre poorly when it is tilted little or the dots are noisy,
  // and f with it (bench calib's free-centre and estimated-prior rows, docs/benchmarks.md).
  CentrePrior centre_prior = CentrePrior::kEstimated;
  // kSigma's sigma (px). Only for a lens whose centre is known to that sigma: a real
  // lens's centre is often tens of pixels from the middle (Willson's camera's is), and a
  // tight prior on the middle then moves f by as much as a wrong centre does.
  double centre_prior_px = 0;
  PlaneSide camera_side = PlaneSide::kAny;  // coplanar points only
  // calibrate_tsai: f's uncertainty is also the delete-a-row (and -column) jackknife's
  // of a grid's points, when that is the larger.
  bool jackknife = true;
  CalibrationQualityOptions quality;

  bool operator==(const TsaiCalibrationOptions&) const = default;
  Problems validate() const;
};

struct TsaiCalibration {
  // Absent when the board is so nearly parallel to the image plane that Tsai's linear
  // f/Tz step has no solution; the report says so.
  std::optional<TsaiCamera> camera;
  CalibrationReport report;
};

// Calibrates from world ↔ pixel correspondences. Points all with z = 0 use the coplanar
// algorithm (sx stays at its initial value), others the non-coplanar one. `initial`
// gives the sensor constants (dx, dy, dpx, dpy, ncx, nfx), the image size, sx and the
// image centre to start from; its f and κ1 are ignored.
//
// Throws omnilux::Error (kInvalidInput) with the reason when the points cannot be
// calibrated: too few, degenerate (collinear, or coplanar data off z = 0 for the
// coplanar algorithm, or coplanar for the non-coplanar one), or mirrored (a left-handed
// world frame, a camera on the wrong side of the plane for `camera_side`, or points that
// image behind the camera).
TsaiCalibration calibrate_tsai(const CalibrationPoints& points, const TsaiIntrinsics& initial,
                               const TsaiCalibrationOptions& options = {});

// Runs the last stage of `options.stages` from `start` (its constants and image size
// stay): a recalibration from a previous camera, or a check that a published solution
// is a minimum. Throws like calibrate_tsai.
TsaiCalibration refine_tsai(const CalibrationPoints& points, const TsaiCamera& start,
                            const TsaiCalibrationOptions& options = {});

}  // namespace omnilux
