// omnilux bench calib: Tsai calibration from one view of the coplanar board against
// OpenCV's calibrateCamera on the same points, over image noise and board tilt.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <numbers>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "bench/stages.h"
#include "core/error.h"
#include "pipeline/calibration/board_calibration.h"
#include "pipeline/calibration/board_layout.h"
#include "pipeline/calibration/multiview_calibration.h"
#include "pipeline/calibration/tsai_calibration.h"
#include "sim/synthetic/synthetic_board.h"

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

// OpenCV's calibrateCamera over several views of one camera: k1 only (Tsai's κ1's
// counterpart), or its default five-coefficient model; f in pixels along y and the RMS.
std::pair<double, double> opencv_views(const std::vector<CalibrationView>& views, cv::Size size, bool k1_only,
                                       bool fixed_principal_point = false) {
  std::vector<std::vector<cv::Point3f>> object(views.size());
  std::vector<std::vector<cv::Point2f>> image(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    for (const CalibrationPoint& p : views[v].points) {
      object[v].emplace_back(float(p.world.x()), float(p.world.y()), 0.0f);
      image[v].emplace_back(float(p.pixel.x()), float(p.pixel.y()));
    }
  }
  cv::Mat K = cv::initCameraMatrix2D(object, image, size, 1.0), dist = cv::Mat::zeros(5, 1, CV_64F);
  K.at<double>(0, 2) = 0.5 * (size.width - 1);
  K.at<double>(1, 2) = 0.5 * (size.height - 1);
  std::vector<cv::Mat> rvecs, tvecs;
  int flags = cv::CALIB_USE_INTRINSIC_GUESS;
  if (k1_only) flags |= cv::CALIB_ZERO_TANGENT_DIST | cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3;
  if (fixed_principal_point) flags |= cv::CALIB_FIX_PRINCIPAL_POINT | cv::CALIB_FIX_ASPECT_RATIO;
  try {
    const double rms = cv::calibrateCamera(object, image, size, K, dist, rvecs, tvecs, flags);
    return {K.at<double>(1, 1), rms};
  } catch (const cv::Exception&) {
    return {NAN, NAN};
  }
}

// Real photographs of circle grids (OpenCV's test images): the views of each camera
// calibrated together, and every view alone against that, with OpenCV's calibrateCamera
// on the same detected points. circles/ holds two 640 × 480 cameras.
void bench_circles_real(Report& report, const std::filesystem::path& root, int repeats) {
  struct Camera {
    const char* name;
    const char* folder;
    const char* prefix;
    BoardPattern pattern;
    int rows, cols;
    std::vector<int> ids;
  };
  const Camera cameras[] = {
      {"circles-A", "circles", "circles", BoardPattern::kSymmetricCircles, 7, 7, {6, 7, 8, 9, 10, 11}},
      {"circles-B", "circles", "circles", BoardPattern::kSymmetricCircles, 7, 7, {2, 3, 4, 5}},
      {"acircles-13x7", "asymmetric_circles", "acircles", BoardPattern::kAsymmetricCircles, 13, 7, {1, 2, 3}},
  };
  for (const Camera& camera : cameras) {
    BoardOptions board;
    board.pattern = camera.pattern;
    board.marker = BoardMarker::kNone;
    board.rows = camera.rows;
    board.cols = camera.cols;
    board.pitch_m = 0.02;
    board.dot_diameter_m = 0.01;
    std::vector<BoardImageView> images;
    for (int id : camera.ids) {
      const std::string name = fmt::format("{}{}.png", camera.prefix, id);
      images.push_back({name, cv::imread((root / camera.folder / name).string(), cv::IMREAD_GRAYSCALE)});
      if (images.back().image.empty()) return;  // not this data set
    }
    const cv::Size size = images.front().image.size();
    TsaiIntrinsics initial = TsaiIntrinsics::from_sensor(1, 1, 1, 1, size.width, size.height);
    initial.cx = 0.5 * (size.width - 1);
    initial.cy = 0.5 * (size.height - 1);
    BoardViewsCalibration multi;
    try {
      multi = calibrate_board_views(images, board, initial, {}, true, true);
    } catch (const Error& e) {
      report.add({"omnilux-multiview", {{"dataset", "circles-real"}, {"camera", camera.name}, {"failed", e.what()}},
                  NAN, {{"failures", 1}}});
      continue;
    }
    const MultiViewCalibration& c = multi.calibration;
    const double f_ref = c.intrinsics.f;
    const double ref_sigma = std::max(c.f_rel_uncertainty, multi.leave_one_out->stddev_rel);
    const nlohmann::json base = {{"dataset", "circles-real"}, {"camera", camera.name}, {"views", camera.ids.size()}};
    const double t_multi = median_time_ms(repeats, [&] { (void)calibrate_board_views(images, board, initial); });
    nlohmann::json params = base;
    params["verdict"] = verdict_name(c.verdict);
    report.add({"omnilux-multiview", params, t_multi,
                {{"f_px", f_ref},
                 {"f_rel_uncertainty", c.f_rel_uncertainty},
                 {"leave_one_out_spread_rel", multi.leave_one_out->spread_rel},
                 {"leave_one_out_stddev_rel", multi.leave_one_out->stddev_rel},
                 {"cx", c.intrinsics.cx},
                 {"cy", c.intrinsics.cy},
                 {"reproj_rms_px", c.rms_px}}});
    for (const bool k1_only : {true, false}) {
      std::pair<double, double> cv_result;
      const double t = median_time_ms(repeats, [&] { cv_result = opencv_views(multi.views, size, k1_only); });
      report.add({k1_only ? "opencv-calibrateCamera-multiview" : "opencv-calibrateCamera-multiview-k5", base, t,
                  {{"f_px", cv_result.first},
                   {"f_rel_vs_omnilux", cv_result.first / f_ref - 1},
                   {"reproj_rms_px", cv_result.second}}});
    }
    // Every view alone, against the views together.
    for (size_t v = 0; v < images.size(); ++v) {
      struct Single {
        const char* name;
        TsaiStages stages;
      };
      for (const Single m : {Single{"omnilux-tsai", TsaiStages::kFull}, Single{"omnilux-tsai-no-centre", TsaiStages::kNoCentre}}) {
        BoardCalibrationOptions options;
        options.tsai.stages = m.stages;
        BoardCalibration single;
        bool failed = false;
        const double t = median_time_ms(repeats, [&] {
          try {
            single = calibrate_board(multi.detections[v], board, initial, options);
          } catch (const Error&) {
            failed = true;
          }
        });
        nlohmann::json p = base;
        p["view"] = images[v].name;
        const CalibrationReport& r = single.calibration.report;
        p["verdict"] = failed ? "rejected" : std::string(verdict_name(r.verdict));
        p["stage"] = r.stage;
        if (failed || !single.calibration.camera) {
          report.add({m.name, p, t, {{"failures", 1}}});
          continue;
        }
        const double f = single.calibration.camera->intrinsics.f;
        const double sigma = std::hypot(r.f_rel_uncertainty, ref_sigma);
        report.add({m.name, p, t,
                    {{"f_px", f},
                     {"f_rel", std::abs(f / f_ref - 1)},
                     {"f_rel_uncertainty", r.f_rel_uncertainty},
                     {"sigmas_from_multiview", std::abs(f / f_ref - 1) / sigma},
                     {"tilt_deg", r.tilt_deg},
                     {"reproj_rms_px", r.rms_px},
                     {"failures", 0}}});
      }
      std::pair<double, double> cv_single;
      const double t = median_time_ms(repeats, [&] {
        cv_single = opencv_views({multi.views[v]}, size, true, /*fixed_principal_point=*/true);
      });
      nlohmann::json p = base;
      p["view"] = images[v].name;
      report.add({"opencv-calibrateCamera-fixed-pp", p, t,
                  {{"f_px", cv_single.first},
                   {"f_rel", std::abs(cv_single.first / f_ref - 1)},
                   {"reproj_rms_px", cv_single.second}}});
    }
  }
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
                      {{"dataset", "synthetic"},
                       {"noise_px", noise},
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
  if (const char* data = std::getenv("OMNILUX_TEST_DATA"); data != nullptr && *data != '\0') {
    bench_circles_real(report, std::filesystem::path(data) / "circle-grids", repeats);
  }
  return report;
}

}  // namespace omnilux::bench
