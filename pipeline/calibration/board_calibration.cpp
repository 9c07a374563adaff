#include "pipeline/calibration/board_calibration.h"

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace omnilux {

BoardCalibration calibrate_board(BoardDetection detection, const BoardOptions& board, const TsaiIntrinsics& initial,
                                 const BoardCalibrationOptions& options) {
  BoardCalibration out;
  out.detection = std::move(detection);
  out.points = out.detection.points();
  TsaiCalibrationOptions tsai = options.tsai;
  tsai.camera_side = PlaneSide::kAbove;
  const bool circles = board.pattern != BoardPattern::kChessboard;
  const bool correct = circles && options.correct_centre_bias;
  // The uncertainty of the first pass is not reported when the bias correction follows.
  TsaiCalibrationOptions first = tsai;
  if (correct) first.jackknife = false;
  out.calibration = calibrate_tsai(out.points, initial, first);
  if (correct && out.calibration.camera) {
    // One correction suffices: the bias changes by a small fraction of itself when the
    // camera moves by the amount the bias moved it.
    out.centre_bias_px.reserve(out.points.size());
    CalibrationPoints corrected = out.points;
    for (size_t i = 0; i < corrected.size(); ++i) {
      const Eigen::Vector2d bias = circle_centre_bias(*out.calibration.camera, out.detection.features[i].feature);
      out.centre_bias_px.push_back(bias);
      corrected[i].pixel -= bias;
    }
    out.calibration = calibrate_tsai(corrected, initial, tsai);
    out.points = std::move(corrected);
  }
  return out;
}

BoardCalibration calibrate_board_image(const cv::Mat& image, const BoardOptions& board, const TsaiIntrinsics& initial,
                                       const BoardCalibrationOptions& options) {
  return calibrate_board(detect_board(image, board, options.detection), board, initial, options);
}

BoardViewsCalibration calibrate_board_views(const std::vector<BoardImageView>& images, const BoardOptions& board,
                                            const TsaiIntrinsics& initial, const MultiViewOptions& options,
                                            bool correct_centre_bias, bool with_leave_one_out) {
  BoardViewsCalibration out;
  for (const BoardImageView& view : images) {
    try {
      out.detections.push_back(detect_board(view.image, board));
    } catch (const Error& e) {
      throw Error(e.code(), view.name + ": " + e.what());
    }
    if (view.image.cols != initial.width || view.image.rows != initial.height) {
      throw Error(ErrorCode::kInvalidInput, fmt::format("{}: {} x {} px, but the views are {} x {}: one camera's views "
                                                        "share one image size",
                                                        view.name, view.image.cols, view.image.rows, initial.width,
                                                        initial.height));
    }
    out.views.push_back({view.name, out.detections.back().points()});
  }
  out.calibration = calibrate_views(out.views, initial, options);
  const bool circles = board.pattern != BoardPattern::kChessboard;
  if (circles && correct_centre_bias) {
    // As for one view: one correction through each view's calibrated camera suffices.
    // Views the fit left out are corrected through the shared intrinsics' fit of them alone.
    for (size_t v = 0; v < out.views.size(); ++v) {
      const ViewFit* fit = nullptr;
      for (const ViewFit& f : out.calibration.views) {
        if (f.name == out.views[v].name) fit = &f;
      }
      if (fit == nullptr) continue;
      CalibrationPoints& points = out.views[v].points;
      for (size_t i = 0; i < points.size(); ++i) {
        points[i].pixel -= circle_centre_bias(fit->camera, out.detections[v].features[i].feature);
      }
    }
    out.calibration = calibrate_views(out.views, initial, options);
  }
  if (with_leave_one_out) {
    std::vector<CalibrationView> used;
    for (const ViewFit& f : out.calibration.views) {
      for (const CalibrationView& v : out.views) {
        if (v.name == f.name) used.push_back(v);
      }
    }
    out.leave_one_out = leave_one_out(used, initial, options);
  }
  return out;
}

cv::Mat draw_calibration_overlay(const cv::Mat& image, const BoardCalibration& result, const BoardOptions& board) {
  cv::Mat canvas;
  if (image.channels() == 1) {
    cv::cvtColor(image, canvas, cv::COLOR_GRAY2BGR);
  } else {
    canvas = image.clone();
  }
  if (canvas.depth() != CV_8U) canvas.convertTo(canvas, CV_8U, 255.0 / 65535.0);
  const int shift = 4;  // subpixel drawing
  const double scale = 1 << shift;
  auto pt = [&](const Eigen::Vector2d& p) { return cv::Point(cvRound(p.x() * scale), cvRound(p.y() * scale)); };
  const int radius = std::max(3, canvas.cols / 200);
  for (const DetectedFeature& f : result.detection.features) {
    cv::circle(canvas, pt(f.pixel), radius * static_cast<int>(scale), cv::Scalar(0, 200, 255), 1, cv::LINE_AA, shift);
  }
  if (!result.calibration.camera) return canvas;
  const TsaiCamera& camera = *result.calibration.camera;
  for (const DetectedFeature& f : result.detection.features) {
    const Eigen::Vector2d p = camera.project(f.feature.world);
    if (!p.allFinite()) continue;
    const cv::Point c = pt(p);
    const int d = radius * static_cast<int>(scale);
    cv::line(canvas, c - cv::Point(d, 0), c + cv::Point(d, 0), cv::Scalar(255, 0, 255), 1, cv::LINE_AA, shift);
    cv::line(canvas, c - cv::Point(0, d), c + cv::Point(0, d), cv::Scalar(255, 0, 255), 1, cv::LINE_AA, shift);
  }
  const double length = 3 * board.pitch_m;
  const Eigen::Vector2d o = camera.project(Eigen::Vector3d::Zero());
  const Eigen::Vector3d axes[3] = {{length, 0, 0}, {0, length, 0}, {0, 0, length}};
  const cv::Scalar colours[3] = {cv::Scalar(0, 0, 255), cv::Scalar(0, 255, 0), cv::Scalar(255, 0, 0)};
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector2d e = camera.project(axes[k]);
    if (o.allFinite() && e.allFinite()) cv::arrowedLine(canvas, pt(o), pt(e), colours[k], 2, cv::LINE_AA, shift, 0.1);
  }
  return canvas;
}

}  // namespace omnilux
