// omnilux bench calib: Tsai calibration from one view of the coplanar board against
// OpenCV's calibrateCamera on the same points, over image noise and board tilt.
#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "bench/stages.h"
#include "core/error.h"
#include "pipeline/board_layout.h"
#include "pipeline/synthetic_board.h"
#include "pipeline/tsai_calibration.h"

namespace omnilux::bench {
namespace {

constexpr int kWidth = 1280, kHeight = 960;
constexpr double kFocalPx = 1400, kDistanceM = 0.45, kKappa1 = -4e-8, kAzimuthDeg = 12;
// The true image centre is off the middle, as real lenses are: the fixed-centre peer
// assumes the middle. The default offset is 13 px (1 % of the width); --quick keeps it
// alone, the full run adds a centred lens (the fixed peer's best case) and one 39 px off.
const Eigen::Vector2d kCentreOffset(11.0, -7.0);
constexpr double kCentreOffsetScales[] = {1.0, 0.0, 3.0};
// The omnilux-tsai-centre-prior row's sigma: 1 % of the image width, about the 13 px the
// true centre is off.
constexpr double kCentrePriorPx = 0.01 * kWidth;

double median_of(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

double rotation_angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a * b.transpose()).angle() * 180.0 / std::numbers::pi;
}

struct Estimate {
  double f = NAN;  // pixels
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d T = Eigen::Vector3d::Constant(NAN);
  double rms_px = NAN;
};

struct Errors {
  std::vector<double> f_rel, rot_deg, trans_rel, rms_px;
  int failures = 0;

  void add(const Estimate& e, const TsaiCamera& truth) {
    if (!std::isfinite(e.f)) {
      ++failures;
      return;
    }
    f_rel.push_back(std::abs(e.f / truth.intrinsics.f - 1));
    rot_deg.push_back(rotation_angle_deg(e.R, truth.R));
    trans_rel.push_back((e.T - truth.T).norm() / truth.T.norm());
    rms_px.push_back(e.rms_px);
  }
  nlohmann::json json() const {
    return {{"f_rel", median_of(f_rel)},
            {"rot_deg", median_of(rot_deg)},
            {"trans_rel", median_of(trans_rel)},
            {"reproj_rms_px", median_of(rms_px)},
            {"failures", failures}};
  }
};

Estimate tsai(const CalibrationPoints& points, CentrePrior centre_prior, double centre_prior_px = 0,
             TsaiStages stages = TsaiStages::kFull) {
  TsaiIntrinsics initial = TsaiIntrinsics::from_sensor(kWidth, kWidth, 1.0, 1.0, kWidth, kHeight);
  initial.cx = 0.5 * (kWidth - 1);
  initial.cy = 0.5 * (kHeight - 1);
  TsaiCalibrationOptions options;
  options.camera_side = PlaneSide::kAbove;
  options.centre_prior = centre_prior;
  options.centre_prior_px = centre_prior_px;
  options.stages = stages;
  Estimate e;
  try {
    const TsaiCalibration c = calibrate_tsai(points, initial, options);
    if (!c.camera) return e;
    e.f = c.camera->focal_px_y();
    e.R = c.camera->R;
    e.T = c.camera->T;
    e.rms_px = c.report.rms_px;
  } catch (const Error&) {
  }
  return e;
}

// One view, k1 only (the counterpart of Tsai's κ1), square pixels; the principal point
// fixed at the middle of the image or free.
Estimate opencv(const CalibrationPoints& points, bool fixed_principal_point) {
  std::vector<std::vector<cv::Point3f>> object(1);
  std::vector<std::vector<cv::Point2f>> image(1);
  for (const CalibrationPoint& p : points) {
    object[0].emplace_back(float(p.world.x()), float(p.world.y()), float(p.world.z()));
    image[0].emplace_back(float(p.pixel.x()), float(p.pixel.y()));
  }
  cv::Mat K = cv::initCameraMatrix2D(object, image, cv::Size(kWidth, kHeight), 1.0);
  K.at<double>(0, 2) = 0.5 * (kWidth - 1);
  K.at<double>(1, 2) = 0.5 * (kHeight - 1);
  cv::Mat dist = cv::Mat::zeros(5, 1, CV_64F);
  std::vector<cv::Mat> rvecs, tvecs;
  int flags = cv::CALIB_USE_INTRINSIC_GUESS | cv::CALIB_FIX_ASPECT_RATIO | cv::CALIB_ZERO_TANGENT_DIST |
              cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3;
  if (fixed_principal_point) flags |= cv::CALIB_FIX_PRINCIPAL_POINT;
  Estimate e;
  try {
    e.rms_px = cv::calibrateCamera(object, image, cv::Size(kWidth, kHeight), K, dist, rvecs, tvecs, flags);
  } catch (const cv::Exception&) {
    return e;
  }
  e.f = K.at<double>(1, 1);
  cv::Mat R;
  cv::Rodrigues(rvecs[0], R);
  cv::cv2eigen(R, e.R);
  cv::cv2eigen(tvecs[0], e.T);
  return e;
}

}  // namespace

Report run_calib_bench(const Options& options) {
  Report report("calib");
  report.set_plot_error("f_rel");
  const int repeats = options.repeats > 0 ? options.repeats : (options.quick ? 2 : 5);
  const int trials = options.quick ? 5 : 20;  // seeded noise draws per (offset, noise, tilt)
  std::vector<double> noises = {0, 0.1, 0.3, 1};
  std::vector<double> tilts = {10, 20, 30, 45, 60, 70, 80};
  if (options.quick) tilts = {20, 60};
  const std::vector<BoardFeature> layout = board_layout(BoardOptions{});
  const int offsets = options.quick ? 1 : static_cast<int>(std::size(kCentreOffsetScales));
  for (int o = 0; o < offsets; ++o) {
    const Eigen::Vector2d centre_offset = kCentreOffsetScales[o] * kCentreOffset;
    for (double tilt : tilts) {
      TsaiCamera truth = board_viewing_camera(tilt, kDistanceM, kFocalPx, kWidth, kHeight, kKappa1, kAzimuthDeg);
      truth.intrinsics.cx += centre_offset.x();
      truth.intrinsics.cy += centre_offset.y();
      for (double noise : noises) {
        std::vector<CalibrationPoints> draws;
        for (int t = 0; t < trials; ++t) draws.push_back(synthetic_points(truth, layout, noise, 1000 + t));
        struct Method {
          const char* name;
          std::function<Estimate(const CalibrationPoints&)> run;
        };
        const Method methods[] = {
            {"omnilux-tsai", [](const CalibrationPoints& p) { return tsai(p, CentrePrior::kEstimated); }},
            {"omnilux-tsai-free-centre", [](const CalibrationPoints& p) { return tsai(p, CentrePrior::kNone); }},
            {"omnilux-tsai-centre-prior",
             [](const CalibrationPoints& p) { return tsai(p, CentrePrior::kSigma, kCentrePriorPx); }},
            // The centre held at the middle: the fixed-centre peer's model.
            {"omnilux-tsai-no-centre",
             [](const CalibrationPoints& p) { return tsai(p, CentrePrior::kNone, 0, TsaiStages::kNoCentre); }},
            {"opencv-calibrateCamera-fixed-pp", [](const CalibrationPoints& p) { return opencv(p, true); }},
            {"opencv-calibrateCamera", [](const CalibrationPoints& p) { return opencv(p, false); }},
        };
        for (const Method& m : methods) {
          Errors errors;
          for (const CalibrationPoints& p : draws) errors.add(m.run(p), truth);
          const double t = median_time_ms(repeats, [&] { (void)m.run(draws.front()); });
          report.add({m.name,
                      {{"noise_px", noise},
                       {"tilt_deg", tilt},
                       {"centre_offset_px", std::round(10 * centre_offset.norm()) / 10},
                       {"points", layout.size()},
                       {"trials", trials}},
                      t,
                      errors.json()});
        }
      }
    }
  }
  return report;
}

}  // namespace omnilux::bench
