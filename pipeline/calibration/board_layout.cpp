#include "pipeline/calibration/board_layout.h"

namespace omnilux {

std::vector<BoardFeature> board_layout(const BoardOptions& board) {
  std::vector<BoardFeature> features;
  features.reserve(static_cast<size_t>(board.rows) * board.cols);
  const bool asymmetric = board.pattern == BoardPattern::kAsymmetricCircles;
  const double diameter = board.pattern == BoardPattern::kChessboard ? 0.0 : board.dot_diameter_m;
  // Centre of the grid's extent, so that the origin is its middle.
  const double x_mid = asymmetric ? 0.5 * board.pitch_m * (board.cols - 1 + (board.rows > 1 ? 0.5 : 0.0))
                                  : 0.5 * board.pitch_m * (board.cols - 1);
  const double y_mid = asymmetric ? 0.25 * board.pitch_m * (board.rows - 1) : 0.5 * board.pitch_m * (board.rows - 1);
  for (int r = 0; r < board.rows; ++r) {
    for (int c = 0; c < board.cols; ++c) {
      BoardFeature f;
      f.row = r;
      f.col = c;
      const double x = asymmetric ? (c + 0.5 * (r % 2)) * board.pitch_m : c * board.pitch_m;
      const double y = asymmetric ? 0.5 * r * board.pitch_m : r * board.pitch_m;
      f.world = {x - x_mid, y - y_mid, 0.0};
      f.diameter_m = diameter;
      if (board.marker == BoardMarker::kCorner && r == 0 && c == 0) f.diameter_m = board.marker_diameter_m;
      features.push_back(f);
    }
  }
  return features;
}

}  // namespace omnilux
