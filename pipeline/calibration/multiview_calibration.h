// Tsai intrinsics from several views of the board (Zhang 2000's setting: one camera,
// the board moved between views). One view at 10–25° of tilt determines f only weakly,
// because f trades against Tz; several views at different tilts separate them. The
// views share f, κ1, the image centre and sx; each has its own pose.
//
// OpenCV's calibrateCamera (k1 only, its radial model) gives the start; a joint
// Levenberg–Marquardt over the shared intrinsics and every view's pose then fits
// Tsai's model (κ1 distorts from the distorted side) in image pixels, so the result is
// the same camera model the single-view calibration and the renderer use.
//
// A view of another camera, or one taken after the zoom or focus changed, does not fit
// the shared intrinsics: its RMS in the joint fit is many times its RMS alone. Such
// views are named (inconsistent_views) and, with drop_inconsistent, left out one at a
// time, the worst first.
//
// The symmetric grid's orientation: each view's points come from detect_board, whose
// convention (+x nearest the image's +u, right-handed, z towards the camera) fixes one
// labelling per view. The labellings of two views differ by a symmetry of the grid,
// which is a rotation of the board about its normal: the intrinsics do not depend on
// it, and every view's pose is right-handed, so the joint fit is consistent.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "core/problem.h"
#include "pipeline/calibration/calibration_point.h"
#include "pipeline/calibration/calibration_report.h"
#include "pipeline/calibration/tsai_camera.h"

namespace omnilux {

struct CalibrationView {
  std::string name;          // the image it came from, for reports and errors
  CalibrationPoints points;  // the board frame: every point at z = 0
};

struct MultiViewOptions {
  bool estimate_centre = true;
  bool estimate_sx = true;  // the horizontal scale: fx / fy in OpenCV's terms
  int max_iterations = 100;
  // A view whose RMS in the joint fit exceeds this many times its RMS alone (and the
  // quality's weak_rms_px) does not share the others' intrinsics.
  double inconsistent_rms_ratio = 4.0;
  bool drop_inconsistent = false;
  CalibrationQualityOptions quality;

  Problems validate() const;
};

struct ViewFit {
  std::string name;
  TsaiCamera camera;  // the shared intrinsics and this view's pose
  int point_count = 0;
  double rms_px = 0, max_px = 0;
  double single_view_rms_px = NAN;  // the view calibrated alone (NaN when it cannot be)
  double single_view_f_px = NAN;
  double tilt_deg = 0;
  bool consistent = true;
};

struct MultiViewCalibration {
  TsaiIntrinsics intrinsics;
  std::vector<ViewFit> views;  // the views of the joint fit, in input order
  std::vector<ViewFit> dropped;  // inconsistent views left out (drop_inconsistent)
  int point_count = 0;
  double rms_px = 0;
  double noise_px = 0;  // per coordinate, sqrt(cost / (2n - parameters))
  double f_rel_uncertainty = 0, kappa1_sigma = 0, cx_sigma_px = 0, cy_sigma_px = 0, sx_sigma = 0;
  double opencv_rms_px = 0;  // of the start
  int iterations = 0;
  CalibrationVerdict verdict = CalibrationVerdict::kOk;
  std::string reason;
};

// Throws omnilux::Error (kInvalidInput) naming the view when a view has too few points,
// a point off z = 0 or not finite, or when fewer than 3 views are given; `initial` gives
// the sensor constants and the image size, which every view shares.
MultiViewCalibration calibrate_views(const std::vector<CalibrationView>& views, const TsaiIntrinsics& initial,
                                     const MultiViewOptions& options = {});

// f calibrated with each view left out in turn: how much the result rests on any one view.
struct LeaveOneOut {
  std::vector<double> f_px;  // per view left out, in input order (NaN where that fit failed)
  double spread_rel = 0;     // (max - min) / the all-view f
  double stddev_rel = 0;
};
LeaveOneOut leave_one_out(const std::vector<CalibrationView>& views, const TsaiIntrinsics& initial,
                          const MultiViewOptions& options = {});

// rms_px, verdict and reason at the top, the intrinsics' uncertainties and every view
// beside them.
nlohmann::json multiview_report_to_json(const MultiViewCalibration& calibration);

}  // namespace omnilux
