#include "pipeline/board_calibration.h"

#include <opencv2/imgproc.hpp>

namespace omnilux {

BoardCalibration calibrate_board(BoardDetection detection, const BoardOptions& board, const TsaiIntrinsics& initial,
                                 const BoardCalibrationOptions& options) {
  BoardCalibration out;
  out.detection = std::move(detection);
  out.points = out.detection.points();
  TsaiCalibrationOptions tsai = options.tsai;
  tsai.camera_side = PlaneSide::kAbove;
  out.calibration = calibrate_tsai(out.points, initial, tsai);
  const bool circles = board.pattern != BoardPattern::kChessboard;
  if (circles && options.correct_centre_bias && out.calibration.camera) {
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
