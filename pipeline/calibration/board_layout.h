// Where the features of the calibration board lie in the world frame the paper
// defines: the board's plane is z = 0, its centre the origin (the centre dot of an odd
// grid), x along the rows (increasing column) and y along the columns (increasing
// row), z = x × y pointing up, out of the printed side.
//
// Row 0, column 0 is the corner at (-x, -y), where the corner marker sits. Seen from
// above with +x to the right, +y points up, away from the viewer at the bottom edge.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "pipeline/calibration/board_options.h"

namespace omnilux {

struct BoardFeature {
  int row = 0;
  int col = 0;
  Eigen::Vector3d world = Eigen::Vector3d::Zero();  // metres
  double diameter_m = 0;  // of the dot; 0 for chessboard corners
};

// Every feature of the board in row-major order (row 0 first). An asymmetric circle
// grid has `cols` dots per row with odd rows shifted by half a period: dot (r, c) is at
// ((2c + r mod 2) pitch / 2, r pitch / 2) before centring, OpenCV's layout with pitch
// the distance between neighbouring dots of a row.
std::vector<BoardFeature> board_layout(const BoardOptions& board);

}  // namespace omnilux
