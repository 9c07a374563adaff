#include "pipeline/calibration/multiview_calibration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <tuple>

#include <Eigen/SVD>
#include <ceres/jet.h>
#include <ceres/rotation.h>
#include <ceres/tiny_solver.h>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "core/error.h"
#include "core/log.h"
#include "pipeline/calibration/tsai_calibration.h"
#include "pipeline/calibration/tsai_residuals.h"

namespace omnilux {
namespace {

using namespace tsai_detail;

constexpr int kShared = 5;  // f, κ1, cx, cy, sx
constexpr int kPose = 6;    // angle-axis, translation
constexpr int kPerView = kShared + kPose;
// The shared parameters, then a view's pose, as tsai_detail's Residuals sees them.
constexpr std::array<int, kPerView> kViewParams = {kF, kKappa1, kCx, kCy, kSx, kRx, kRy, kRz, kTx, kTy, kTz};
constexpr int kMinViews = 3;    // Zhang: two views fix f and the centre without skew only in general position
constexpr int kMinPoints = 11;  // per view, as single-view Tsai needs for the full optimisation

[[noreturn]] void reject(const std::string& reason) {
  throw Error(ErrorCode::kInvalidInput, "multi-view calibration: " + reason);
}

double rad_to_deg(double rad) { return rad * 180.0 / std::numbers::pi; }

double tilt_of(const Eigen::Matrix3d& R) { return rad_to_deg(std::acos(std::clamp(std::abs(R(2, 2)), 0.0, 1.0))); }

// The joint least-squares problem over the shared intrinsics and every view's pose, in
// image pixels, shaped for ceres::TinySolver with a dynamic parameter count.
class JointProblem {
 public:
  using Scalar = double;
  enum { NUM_RESIDUALS = Eigen::Dynamic, NUM_PARAMETERS = Eigen::Dynamic };

  JointProblem(const std::vector<const CalibrationView*>& views, const TsaiIntrinsics& constants, const Region& region,
               bool estimate_centre, bool estimate_sx)
      : views_(views), constants_(constants), region_(region), centre_(estimate_centre), sx_(estimate_sx) {
    for (const CalibrationView* v : views_) residuals_ += 2 * static_cast<int>(v->points.size());
  }

  int NumResiduals() const { return residuals_; }
  int NumParameters() const { return kShared + kPose * static_cast<int>(views_.size()); }

  bool operator()(const double* x, double* residuals, double* jacobian) const {
    using Jet = ceres::Jet<double, kPerView>;
    const Params base{};
    std::array<double, kPerView> unit;
    unit.fill(1.0);
    int row = 0;
    for (size_t v = 0; v < views_.size(); ++v) {
      Residuals<kPerView> functor(views_[v]->points, constants_, base, kViewParams, unit, TsaiCost::kImagePixels);
      functor.set_region(region_);
      const int n = functor.NumResiduals();
      std::array<double, kPerView> xv;
      for (int i = 0; i < kShared; ++i) xv[i] = x[i];
      for (int i = 0; i < kPose; ++i) xv[kShared + i] = x[kShared + kPose * v + i];
      if (jacobian == nullptr) {
        functor(xv.data(), residuals + row);
      } else {
        std::array<Jet, kPerView> xj;
        for (int i = 0; i < kPerView; ++i) xj[i] = Jet(xv[i], i);
        std::vector<Jet> r(n);
        functor(xj.data(), r.data());
        const int rows = NumResiduals();
        for (int k = 0; k < n; ++k) {
          residuals[row + k] = r[k].a;
          for (int i = 0; i < kShared; ++i) {
            const bool held = (!centre_ && (i == 2 || i == 3)) || (!sx_ && i == 4);
            jacobian[static_cast<size_t>(i) * rows + row + k] = held ? 0.0 : r[k].v[i];
          }
          for (int i = 0; i < kPose; ++i) {
            jacobian[static_cast<size_t>(kShared + kPose * v + i) * rows + row + k] = r[k].v[kShared + i];
          }
        }
        // The other views' poses do not move this view's residuals.
        for (size_t w = 0; w < views_.size(); ++w) {
          if (w == v) continue;
          for (int i = 0; i < kPose; ++i) {
            double* column = jacobian + static_cast<size_t>(kShared + kPose * w + i) * rows;
            std::fill(column + row, column + row + n, 0.0);
          }
        }
      }
      row += n;
    }
    return true;
  }

 private:
  std::vector<const CalibrationView*> views_;
  TsaiIntrinsics constants_;
  Region region_;
  bool centre_, sx_;
  int residuals_ = 0;
};

void check_views(const std::vector<CalibrationView>& views, const TsaiIntrinsics& initial) {
  if (const Problems problems = initial.validate(); !problems.empty()) {
    throw Error(ErrorCode::kInvalidArgument,
                "multi-view calibration: camera constants: " + problems.front().field + ": " + problems.front().message);
  }
  if (!(initial.width > 0 && initial.height > 0)) {
    throw Error(ErrorCode::kInvalidArgument, "multi-view calibration: the image size is unknown");
  }
  if (static_cast<int>(views.size()) < kMinViews) {
    reject(fmt::format("{} view(s); the intrinsics need at least {} views of the board at different tilts",
                       views.size(), kMinViews));
  }
  for (size_t v = 0; v < views.size(); ++v) {
    for (size_t w = 0; w < v; ++w) {
      if (views[w].name == views[v].name) reject(views[v].name + ": the view is given twice");
    }
  }
  for (const CalibrationView& view : views) {
    if (static_cast<int>(view.points.size()) < kMinPoints) {
      reject(fmt::format("{}: {} points; a view needs at least {}", view.name, view.points.size(), kMinPoints));
    }
    for (const CalibrationPoint& p : view.points) {
      if (!p.world.allFinite() || !p.pixel.allFinite()) reject(view.name + ": a point is not a finite number");
      if (p.world.z() != 0) reject(view.name + ": a point is off the board plane (z != 0)");
      if (!(p.pixel.x() > -1 && p.pixel.x() < initial.width && p.pixel.y() > -1 && p.pixel.y() < initial.height)) {
        reject(fmt::format("{}: a point at ({:.1f}, {:.1f}) px lies outside the {} x {} image", view.name,
                           p.pixel.x(), p.pixel.y(), initial.width, initial.height));
      }
    }
  }
}

// OpenCV's calibrateCamera, k1 only: the start, as Tsai parameters (shared, then poses).
Eigen::VectorXd opencv_start(const std::vector<const CalibrationView*>& views, const TsaiIntrinsics& k,
                             const MultiViewOptions& options, double* rms) {
  std::vector<std::vector<cv::Point3f>> object(views.size());
  std::vector<std::vector<cv::Point2f>> image(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    for (const CalibrationPoint& p : views[v]->points) {
      object[v].emplace_back(static_cast<float>(p.world.x()), static_cast<float>(p.world.y()), 0.0f);
      image[v].emplace_back(static_cast<float>(p.pixel.x()), static_cast<float>(p.pixel.y()));
    }
  }
  const cv::Size size(k.width, k.height);
  cv::Mat K, dist = cv::Mat::zeros(5, 1, CV_64F);
  std::vector<cv::Mat> rvecs, tvecs;
  int flags = cv::CALIB_USE_INTRINSIC_GUESS | cv::CALIB_ZERO_TANGENT_DIST | cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3;
  if (!options.estimate_sx) flags |= cv::CALIB_FIX_ASPECT_RATIO;
  if (!options.estimate_centre) flags |= cv::CALIB_FIX_PRINCIPAL_POINT;
  std::string names;
  for (const CalibrationView* v : views) names += (names.empty() ? "" : ", ") + v->name;
  try {
    K = cv::initCameraMatrix2D(object, image, size, 1.0);
    K.at<double>(0, 2) = k.cx;
    K.at<double>(1, 2) = k.cy;
    *rms = cv::calibrateCamera(object, image, size, K, dist, rvecs, tvecs, flags);
  } catch (const cv::Exception& e) {
    reject(fmt::format("views {}: OpenCV's calibrateCamera found no start ({})", names, e.err));
  }
  const double fx = K.at<double>(0, 0), fy = K.at<double>(1, 1);
  if (!(std::isfinite(fx) && std::isfinite(fy) && fx > 0 && fy > 0 && std::isfinite(dist.at<double>(0)))) {
    reject(fmt::format("views {}: OpenCV's calibrateCamera ended without a finite focal length", names));
  }
  Eigen::VectorXd x(kShared + kPose * views.size());
  x[0] = fy * k.dpy;                             // f, sensor units
  x[1] = -dist.at<double>(0) / (x[0] * x[0]);    // κ1 ≈ -k1 / f² (the inverse model to first order)
  x[2] = K.at<double>(0, 2);
  x[3] = K.at<double>(1, 2);
  x[4] = options.estimate_sx ? fx * k.dpx / x[0] : k.sx;
  if (!options.estimate_centre) {
    x[2] = k.cx;
    x[3] = k.cy;
  }
  for (size_t v = 0; v < views.size(); ++v) {
    for (int i = 0; i < 3; ++i) {
      x[kShared + kPose * v + i] = rvecs[v].at<double>(i);
      x[kShared + kPose * v + 3 + i] = tvecs[v].at<double>(i);
    }
  }
  return x;
}

TsaiCamera view_camera(const Eigen::VectorXd& x, size_t v, const TsaiIntrinsics& constants) {
  Params p{};
  p[kF] = x[0];
  p[kKappa1] = x[1];
  p[kCx] = x[2];
  p[kCy] = x[3];
  p[kSx] = x[4];
  for (int i = 0; i < kPose; ++i) p[kRx + i] = x[kShared + kPose * v + i];
  return camera_from_params(p, constants);
}

// The joint fit of `views` (no consistency check).
MultiViewCalibration fit(const std::vector<const CalibrationView*>& views, const TsaiIntrinsics& initial,
                         const MultiViewOptions& options) {
  MultiViewCalibration out;
  Eigen::VectorXd x = opencv_start(views, initial, options, &out.opencv_rms_px);
  // The physically possible region of the single-view calibration, over every view's points.
  CalibrationPoints all;
  for (const CalibrationView* v : views) all.insert(all.end(), v->points.begin(), v->points.end());
  const Region region = physical_region(all, initial);
  if (!region.contains(x[0], x[2], x[3])) {
    reject(fmt::format("OpenCV's start (f = {:.4g} px, centre ({:.1f}, {:.1f})) is outside the physically possible "
                       "cameras: the views do not determine the intrinsics",
                       x[0] / initial.dpy, x[2], x[3]));
  }
  const JointProblem problem(views, initial, region, options.estimate_centre, options.estimate_sx);
  ceres::TinySolver<JointProblem> solver;
  solver.options.max_num_iterations = options.max_iterations;
  Eigen::VectorXd r0(problem.NumResiduals());
  problem(x.data(), r0.data(), nullptr);
  // As the single-view stages: stop when a step lowers the cost by less than 1e-12 of
  // the starting cost, or changes the parameters by a relative 1e-12.
  solver.options.parameter_tolerance = 1e-12;
  solver.options.gradient_tolerance = 1e-15;
  solver.options.function_tolerance = 1e-12 * r0.squaredNorm();
  solver.options.cost_threshold = 0;
  out.iterations = solver.Solve(problem, &x).iterations;

  Eigen::VectorXd residuals(problem.NumResiduals());
  Eigen::MatrixXd J(problem.NumResiduals(), problem.NumParameters());
  problem(x.data(), residuals.data(), J.data());
  out.intrinsics = view_camera(x, 0, initial).intrinsics;

  int row = 0;
  double sum2 = 0;
  for (size_t v = 0; v < views.size(); ++v) {
    ViewFit fit;
    fit.name = views[v]->name;
    fit.camera = view_camera(x, v, initial);
    fit.point_count = static_cast<int>(views[v]->points.size());
    double view2 = 0;
    for (int k = 0; k < fit.point_count; ++k, row += 2) {
      const double e2 = residuals.segment<2>(row).squaredNorm();
      view2 += e2;
      fit.max_px = std::max(fit.max_px, std::sqrt(e2));
    }
    sum2 += view2;
    fit.rms_px = std::sqrt(view2 / fit.point_count);
    fit.tilt_deg = tilt_of(fit.camera.R);
    out.point_count += fit.point_count;
    out.views.push_back(std::move(fit));
  }
  out.rms_px = std::sqrt(sum2 / out.point_count);

  // Uncertainty of the estimated intrinsics: sigma² (JᵀJ)⁻¹ through an SVD of the
  // column-scaled Jacobian (held parameters' columns left out).
  std::vector<int> free;
  for (int i = 0; i < problem.NumParameters(); ++i) {
    const bool held = (!options.estimate_centre && (i == 2 || i == 3)) || (!options.estimate_sx && i == 4);
    if (!held) free.push_back(i);
  }
  const int m = static_cast<int>(free.size());
  const int dof = problem.NumResiduals() - m;
  out.noise_px = dof > 0 ? std::sqrt(residuals.squaredNorm() / dof) : std::numeric_limits<double>::infinity();
  const double sigma = std::max(out.noise_px, options.quality.noise_floor_px);
  Eigen::MatrixXd Jf(J.rows(), m);
  for (int j = 0; j < m; ++j) Jf.col(j) = J.col(free[j]);
  const Eigen::VectorXd norms = Jf.colwise().norm().transpose();
  std::vector<double> sigmas(problem.NumParameters(), std::numeric_limits<double>::infinity());
  if ((norms.array() > 0).all() && dof > 0) {
    const Eigen::BDCSVD<Eigen::MatrixXd> svd(Jf * norms.cwiseInverse().asDiagonal(), Eigen::ComputeThinV);
    const Eigen::VectorXd& s = svd.singularValues();
    constexpr double kRankTolerance = 1e-12;  // unit columns: below this the parameters are dependent
    if (s(m - 1) > kRankTolerance * s(0)) {
      const Eigen::MatrixXd V = svd.matrixV() * s.cwiseInverse().asDiagonal();
      for (int j = 0; j < m; ++j) sigmas[free[j]] = sigma * V.row(j).norm() / norms[j];
    }
  }
  out.f_rel_uncertainty = sigmas[0] / x[0];
  out.kappa1_sigma = sigmas[1];
  out.cx_sigma_px = options.estimate_centre ? sigmas[2] : 0.0;
  out.cy_sigma_px = options.estimate_centre ? sigmas[3] : 0.0;
  out.sx_sigma = options.estimate_sx ? sigmas[4] : 0.0;
  return out;
}

// Each view alone (the default single-view calibration): its RMS and f.
void single_view_fits(const std::vector<const CalibrationView*>& views, const TsaiIntrinsics& initial,
                      MultiViewCalibration& out) {
  for (size_t v = 0; v < views.size(); ++v) {
    try {
      TsaiCalibrationOptions single;
      single.camera_side = PlaneSide::kAbove;
      single.jackknife = false;  // its RMS and f only
      const TsaiCalibration c = calibrate_tsai(views[v]->points, initial, single);
      if (c.camera) {
        out.views[v].single_view_rms_px = c.report.rms_px;
        out.views[v].single_view_f_px = c.camera->focal_px_y();
      }
    } catch (const Error&) {
      // Alone the view is not calibratable; the joint fit may still use it.
    }
  }
}

// Index of the least consistent view, or -1 when every view fits.
int worst_inconsistent(MultiViewCalibration& out, const MultiViewOptions& options) {
  int worst = -1;
  double worst_ratio = 0;
  for (size_t v = 0; v < out.views.size(); ++v) {
    ViewFit& view = out.views[v];
    const double alone = std::isfinite(view.single_view_rms_px) ? view.single_view_rms_px : 0.0;
    const double ratio = alone > 0 ? view.rms_px / alone : std::numeric_limits<double>::infinity();
    view.consistent = !(view.rms_px > options.quality.weak_rms_px && ratio > options.inconsistent_rms_ratio);
    if (!view.consistent && ratio > worst_ratio) {
      worst_ratio = ratio;
      worst = static_cast<int>(v);
    }
  }
  return worst;
}

void judge(MultiViewCalibration& out, const MultiViewOptions& options) {
  VerdictFindings findings;
  std::string inconsistent;
  for (const ViewFit& view : out.views) {
    if (view.consistent) continue;
    inconsistent += fmt::format("{}{} (RMS {:.2f} px in the joint fit, {:.2f} px alone)", inconsistent.empty() ? "" : ", ",
                                view.name, view.rms_px, view.single_view_rms_px);
  }
  if (!inconsistent.empty()) {
    findings.ill.push_back(
        "views that do not share the others' intrinsics (another camera, or the zoom or focus changed): " +
        inconsistent);
  }
  findings.add_f_uncertainty(out.f_rel_uncertainty, options.quality, "these views");
  findings.add_rms(out.rms_px, options.quality);
  if (static_cast<int>(out.views.size()) < kMinViews) {
    findings.ill.push_back(fmt::format("only {} consistent views", out.views.size()));
  }
  if (!out.dropped.empty()) {
    std::string names;
    for (const ViewFit& d : out.dropped) names += (names.empty() ? "" : ", ") + d.name;
    findings.weak.push_back("left out as inconsistent: " + names);
  }
  std::tie(out.verdict, out.reason) = findings.decide(fmt::format(
      "{} views, RMS {:.3f} px, f to ±{:.3f}%", out.views.size(), out.rms_px, 100 * out.f_rel_uncertainty));
}

}  // namespace

Problems MultiViewOptions::validate() const {
  Problems problems;
  if (max_iterations < 1) problems.push_back({"max_iterations", "must be at least 1"});
  if (!(inconsistent_rms_ratio > 1 && std::isfinite(inconsistent_rms_ratio))) {
    problems.push_back({"inconsistent_rms_ratio", "must be a finite number above 1"});
  }
  append_problems(problems, "quality", quality.validate());
  return problems;
}

MultiViewCalibration calibrate_views(const std::vector<CalibrationView>& views, const TsaiIntrinsics& initial,
                                     const MultiViewOptions& options) {
  if (const Problems problems = options.validate(); !problems.empty()) {
    throw Error(ErrorCode::kInvalidArgument,
                "multi-view calibration options: " + problems.front().field + ": " + problems.front().message);
  }
  check_views(views, initial);
  std::vector<const CalibrationView*> used;
  for (const CalibrationView& v : views) used.push_back(&v);
  std::vector<ViewFit> dropped;
  MultiViewCalibration out;
  for (;;) {
    out = fit(used, initial, options);
    single_view_fits(used, initial, out);
    const int worst = worst_inconsistent(out, options);
    if (worst < 0 || !options.drop_inconsistent || static_cast<int>(used.size()) <= kMinViews) break;
    dropped.push_back(out.views[worst]);
    used.erase(used.begin() + worst);
  }
  out.dropped = std::move(dropped);
  judge(out, options);
  module_logger("pipeline")->debug("multi-view calibration: {} views, f {:.6g}, RMS {:.4f} px, {} ({})",
                                   out.views.size(), out.intrinsics.f, out.rms_px, verdict_name(out.verdict),
                                   out.reason);
  return out;
}

LeaveOneOut leave_one_out(const std::vector<CalibrationView>& views, const TsaiIntrinsics& initial,
                          const MultiViewOptions& options) {
  LeaveOneOut out;
  const MultiViewCalibration all = calibrate_views(views, initial, options);
  const double f_all = all.intrinsics.f / initial.dpy;
  MultiViewOptions each = options;
  each.drop_inconsistent = false;
  double lo = f_all, hi = f_all, sum = 0, sum2 = 0;
  int n = 0;
  for (size_t v = 0; v < views.size(); ++v) {
    std::vector<CalibrationView> rest;
    for (size_t w = 0; w < views.size(); ++w) {
      if (w != v) rest.push_back(views[w]);
    }
    double f = NAN;
    if (static_cast<int>(rest.size()) >= kMinViews) {
      try {
        f = calibrate_views(rest, initial, each).intrinsics.f / initial.dpy;
      } catch (const Error&) {
      }
    }
    out.f_px.push_back(f);
    if (std::isfinite(f)) {
      lo = std::min(lo, f);
      hi = std::max(hi, f);
      sum += f;
      sum2 += f * f;
      ++n;
    }
  }
  out.spread_rel = (hi - lo) / f_all;
  // The jackknife's standard error of f: sqrt((n - 1) / n Σ (f_i - mean)²).
  out.stddev_rel = n > 1 ? std::sqrt(std::max(0.0, (n - 1.0) / n * (sum2 - sum * sum / n))) / f_all : NAN;
  return out;
}

nlohmann::json multiview_report_to_json(const MultiViewCalibration& c) {
  auto number = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  auto view_json = [&](const ViewFit& v) {
    return nlohmann::json{{"image", v.name},
                          {"points", v.point_count},
                          {"rms_px", number(v.rms_px)},
                          {"max_px", number(v.max_px)},
                          {"tilt_deg", number(v.tilt_deg)},
                          {"single_view_rms_px", number(v.single_view_rms_px)},
                          {"single_view_f_px", number(v.single_view_f_px)},
                          {"consistent", v.consistent}};
  };
  nlohmann::json views = nlohmann::json::array(), dropped = nlohmann::json::array();
  for (const ViewFit& v : c.views) views.push_back(view_json(v));
  for (const ViewFit& v : c.dropped) dropped.push_back(view_json(v));
  nlohmann::json j;
  j["rms_px"] = number(c.rms_px);
  j["verdict"] = verdict_name(c.verdict);
  j["reason"] = c.reason;
  j["report"] = {{"multi_view", true},
                 {"views", views},
                 {"dropped", dropped},
                 {"point_count", c.point_count},
                 {"noise_px", number(c.noise_px)},
                 {"f_rel_uncertainty", number(c.f_rel_uncertainty)},
                 {"kappa1_sigma", number(c.kappa1_sigma)},
                 {"cx_sigma_px", number(c.cx_sigma_px)},
                 {"cy_sigma_px", number(c.cy_sigma_px)},
                 {"sx_sigma", number(c.sx_sigma)},
                 {"opencv_start_rms_px", number(c.opencv_rms_px)},
                 {"iterations", c.iterations}};
  return j;
}

}  // namespace omnilux
