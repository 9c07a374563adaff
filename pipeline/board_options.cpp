#include "pipeline/board_options.h"

#include <cmath>

namespace omnilux {

Problems BoardOptions::validate() const {
  Problems problems;
  if (rows < 3) problems.push_back({"rows", "must be at least 3"});
  if (cols < 3) problems.push_back({"cols", "must be at least 3"});
  if (!(pitch_m > 0) || !std::isfinite(pitch_m)) problems.push_back({"pitch_m", "must be positive"});
  if (pattern != BoardPattern::kChessboard) {
    if (!(dot_diameter_m > 0) || !std::isfinite(dot_diameter_m)) {
      problems.push_back({"dot_diameter_m", "must be positive"});
    } else if (pitch_m > 0 && dot_diameter_m >= pitch_m) {
      problems.push_back({"dot_diameter_m", "must be smaller than pitch_m, or the dots touch"});
    }
  }
  if (marker == BoardMarker::kCorner && pattern != BoardPattern::kSymmetricCircles) {
    problems.push_back({"marker", "a corner marker only applies to symmetric circle grids"});
  }
  if (marker == BoardMarker::kCorner && pattern == BoardPattern::kSymmetricCircles) {
    if (!(marker_diameter_m > dot_diameter_m) || !std::isfinite(marker_diameter_m)) {
      problems.push_back({"marker_diameter_m", "must be larger than dot_diameter_m"});
    } else if (marker_diameter_m >= pitch_m) {
      problems.push_back({"marker_diameter_m", "must be smaller than pitch_m, or the marker touches its neighbours"});
    }
  }
  if (!(albedo > 0 && albedo <= 1)) problems.push_back({"albedo", "must be in (0, 1]"});
  return problems;
}

}  // namespace omnilux
