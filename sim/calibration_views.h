// The calibration board held in the air for a multi-view (Zhang-style) calibration of
// the viewport camera's intrinsics: a deterministic pose per view index, as an operator
// would hold the card in front of the camera at a new tilt each time.
//
// View i turns the board, facing the camera squarely (its +x along the image's +u, +y
// up the image, +z towards the camera), by an in-plane rotation within ±25° about its z,
// then tilts it by 20°–45° about an axis in the image plane whose direction varies from
// view to view; the tilts of views 0, 1, 2, 3, ... are 20°, 45°, 32.5°, 26.25°, ...
// (halving the gaps), so that any few views span the range. Its distance is chosen so
// that the dots (with their radius) fill 68 %–82 % of the image along the side that
// binds, their bounding box centred within 5 % of the image size of the image centre:
// every dot is in view, with a margin, whatever the camera (a scene's scaled image,
// another lens), and for the lab's viewport, 0.5–0.7 m from the camera, the card is held
// well above the table (its lowest corner 8 cm or more). The board keeps its own
// right-handed frame, z out of the printed face, which faces the camera.
#pragma once

#include <Eigen/Core>

#include "pipeline/calibration/tsai_camera.h"
#include "sim/board_print.h"

namespace omnilux {

// The tilt of view `index` (≥ 0), degrees: the angle between the board's plane and the
// image plane.
double calibration_view_tilt_deg(int index);

// The pose of view `index` (≥ 0) in front of `viewport`, whose intrinsics give the image
// size. Throws omnilux::Error (kInvalidArgument) for a negative index or an image size
// of zero.
BoardPose calibration_view_pose(const TsaiCamera& viewport, const BoardPrint& board, int index);

}  // namespace omnilux
