// The text formats of Willson's Tsai calibration release (tsai-30b3).
#pragma once

#include <string>

#include "core/result.h"
#include "pipeline/calibration/calibration_point.h"
#include "pipeline/calibration/tsai_camera.h"

namespace omnilux {

// Calibration data (cd): one point a line, "xw yw zw Xf Yf" (world units, pixels).
Result<CalibrationPoints> load_willson_points(const std::string& path);

// A calibrated camera (cp + cc): the 19 numbers "Ncx Nfx dx dy dpx dpy Cx Cy sx f kappa1
// Tx Ty Tz Rx Ry Rz p1 p2", after optional lines of text; R = Rz Ry Rx. The image size
// is unknown (0).
Result<TsaiCamera> load_willson_camera(const std::string& path);

}  // namespace omnilux
