// Detection of the calibration board in an image: the features of `[board]` with
// subpixel centres, ordered, and labelled with their world coordinates (board_layout.h).
//
// Circle grids: OpenCV's findCirclesGrid finds and orders the blobs; each dot is then
// refined to the intensity-weighted centroid of its darkness inside a window that is
// the image of a board-plane disk half way to the nearest neighbour (a local affine map
// fitted to the neighbours, so it holds under perspective and lens distortion); the
// darkness is measured from a plane fitted to the paper around the dot, so that uneven
// light does not pull the centroid towards the darker side. The
// centroid is that of the imaged ellipse, which under perspective is not the image of
// the circle's centre: circle_centre_bias() gives that offset for a calibrated camera,
// and the calibration removes it (calibrate_board_image). Chessboards:
// findChessboardCornersSB's subpixel corners.
//
// World frame and the symmetric grid's ambiguity. Every assignment of the detected
// points to the board's features that the board's symmetry allows (4 rotations of a
// square grid, 2 of a rectangular one, with or without a mirror where the layout has
// one) is considered; only right-handed ones are kept — the board's z axis points
// towards the camera, so +x then +y turn clockwise in the image (rows grow downwards).
// Of those, by convention, +x is the board direction closest to the image's rightward
// +u axis (so +y points up the image, and row 0, column 0 is the lower-left dot); with
// `[board] marker = "corner"` the larger dot is row 0, column 0 instead.
#pragma once

#include <stop_token>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "pipeline/calibration/board_layout.h"
#include "pipeline/calibration/board_options.h"
#include "pipeline/calibration/calibration_point.h"
#include "pipeline/calibration/tsai_camera.h"

namespace omnilux {

enum class BoardOrientation {
  kConvention,  // +x closest to the image's +u axis
  kMarker,      // the corner marker at row 0, column 0
  kUnique,      // the layout has only one right-handed assignment (asymmetric grids)
};
std::string_view orientation_name(BoardOrientation orientation);  // "convention", "marker", "unique"

struct DetectedFeature {
  BoardFeature feature;            // row, column, world position (metres), diameter
  Eigen::Vector2d pixel;           // refined centre (pixels, centres of pixels on integers)
  Eigen::Vector2d coarse_pixel;    // the building block's centre before refinement
  double area_px = 0;              // imaged area of the dot (circles); 0 for corners
};

struct BoardDetection {
  std::vector<DetectedFeature> features;  // in board order (row-major)
  BoardOrientation orientation = BoardOrientation::kConvention;
  int blobs_found = 0;  // dot-like blobs in the image (circle grids)

  CalibrationPoints points() const;
};

struct BoardDetectionOptions {
  bool refine = true;  // circles: the weighted-centroid refinement (false: the building block's centres)
  int refine_iterations = 3;
  // Checked between the detection's passes: a request ends it with Error(kCancelled).
  std::stop_token stop;
};

// Throws Error(kInvalidInput) when the board is not found, saying how many features
// (blobs, for circle grids) were found and how many the board has; when the board is
// mirrored (no right-handed assignment exists); when the marker is not the largest
// corner dot; when more dot-like blobs are found than a board and some clutter give;
// Error(kCancelled) soon after options.stop is requested. `image`: 8- or 16-bit, grey
// or colour (B, G, R).
BoardDetection detect_board(const cv::Mat& image, const BoardOptions& board, const BoardDetectionOptions& options = {});

// Image of the centroid of the dot's disk minus the image of its centre, through
// `camera` (pixels): the perspective (and distortion) bias of a refined dot centre.
Eigen::Vector2d circle_centre_bias(const TsaiCamera& camera, const BoardFeature& dot);

}  // namespace omnilux
