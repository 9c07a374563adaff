#include "pipeline/calibration/board_options.h"

#include <cmath>

#include "core/checks.h"

namespace omnilux {

Problems BoardOptions::validate() const {
  Problems problems;
  // A printed board of more dots per side than this does not fit one image's detector.
  constexpr int kMaxDotsPerSide = 100;
  check::integer(problems, "rows", rows, 3, kMaxDotsPerSide);
  check::integer(problems, "cols", cols, 3, kMaxDotsPerSide);
  // The board lies on the table: a pitch of a metre is already more than the table.
  check::number(problems, "pitch_m", pitch_m, {0, 1, "m", true});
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
