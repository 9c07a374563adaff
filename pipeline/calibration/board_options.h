// Options of the calibration board that defines the world frame: [board] in the config.
#pragma once

#include "core/enum_names.h"
#include "core/problem.h"

namespace omnilux {

enum class BoardPattern { kSymmetricCircles, kAsymmetricCircles, kChessboard };
inline constexpr EnumNames<BoardPattern, 3> kBoardPatternNames{{{BoardPattern::kSymmetricCircles, "symmetric_circles"},
                                                                {BoardPattern::kAsymmetricCircles, "asymmetric_circles"},
                                                                {BoardPattern::kChessboard, "chessboard"}}};

// How the 4-fold ambiguity of a square symmetric grid is resolved.
enum class BoardMarker {
  kNone,    // by convention: the image-space ordering rule of the detector
  kCorner,  // a larger dot (marker_diameter_m) at row 0, column 0 fixes the orientation
};
inline constexpr EnumNames<BoardMarker, 2> kBoardMarkerNames{{{BoardMarker::kNone, "none"},
                                                              {BoardMarker::kCorner, "corner"}}};

struct BoardOptions {
  BoardPattern pattern = BoardPattern::kSymmetricCircles;
  int rows = 9;  // the paper's board: 9 x 9 = 81 dots
  int cols = 9;
  double pitch_m = 0.025;          // centre-to-centre spacing
  double dot_diameter_m = 0.0125;  // circles only
  BoardMarker marker = BoardMarker::kNone;
  double marker_diameter_m = 0.019;  // the corner marker's diameter (marker = "corner")
  double albedo = 0.8;             // diffuse reflectance of the board's white, for the photometric link

  bool operator==(const BoardOptions&) const = default;

  Problems validate() const;
};

}  // namespace omnilux
