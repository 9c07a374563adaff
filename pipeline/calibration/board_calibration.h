// Tsai calibration of a camera from one image of the board: detection, calibration,
// and the removal of the perspective bias of circle centres.
//
// A dot's refined centre is the centroid of its imaged ellipse, which is not the image
// of the dot's centre under perspective: the part of the disk nearer the camera images
// larger. The bias grows with the dot's size and the board's tilt: for the default
// board (12.5 mm dots) seen at 60° from 0.45 m with a 1400 px lens it exceeds 0.05 px
// at the near dots (tests/pipeline/board_detection_test.cpp), comparable to the noise
// of a refined centre, and it is systematic, so it biases f. It is removed by
// calibrating, predicting each dot's bias with circle_centre_bias() through the
// calibrated camera, subtracting it from the
// measured centres and calibrating again (Heikkilä 2000).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "pipeline/calibration/board_detection.h"
#include "pipeline/calibration/multiview_calibration.h"
#include "pipeline/calibration/tsai_calibration.h"

namespace omnilux {

struct BoardCalibrationOptions {
  TsaiCalibrationOptions tsai;  // camera_side is forced to kAbove: the board frame has z towards the camera
  BoardDetectionOptions detection;
  bool correct_centre_bias = true;  // circle grids
};

struct BoardCalibration {
  BoardDetection detection;
  TsaiCalibration calibration;
  CalibrationPoints points;                    // what the final calibration used
  std::vector<Eigen::Vector2d> centre_bias_px;  // per feature, removed from the detected centres; empty if not
};

// Calibrates from already detected features.
BoardCalibration calibrate_board(BoardDetection detection, const BoardOptions& board, const TsaiIntrinsics& initial,
                                 const BoardCalibrationOptions& options = {});

// Detects the board in `image`, then calibrates. Throws like detect_board and calibrate_tsai.
BoardCalibration calibrate_board_image(const cv::Mat& image, const BoardOptions& board, const TsaiIntrinsics& initial,
                                       const BoardCalibrationOptions& options = {});

// The intrinsics from several images of the board (multiview_calibration.h): each is
// detected, the views calibrated together, then the circle centres' perspective bias
// removed through each view's camera and the views calibrated again.
struct BoardImageView {
  std::string name;  // for reports and errors
  cv::Mat image;
};
struct BoardViewsCalibration {
  std::vector<BoardDetection> detections;  // per input view
  std::vector<CalibrationView> views;      // the points the final calibration used
  MultiViewCalibration calibration;
  std::optional<LeaveOneOut> leave_one_out;  // with `with_leave_one_out`
};
// Throws Error naming the view when one is not found or cannot be used.
BoardViewsCalibration calibrate_board_views(const std::vector<BoardImageView>& images, const BoardOptions& board,
                                            const TsaiIntrinsics& initial, const MultiViewOptions& options = {},
                                            bool correct_centre_bias = true, bool with_leave_one_out = false);

// Detected centres, reprojected centres and the board's axes (x red, y green, z blue,
// one pitch × 3 long, from the origin) drawn over `image` (8-bit, grey or colour).
cv::Mat draw_calibration_overlay(const cv::Mat& image, const BoardCalibration& result, const BoardOptions& board);

}  // namespace omnilux
