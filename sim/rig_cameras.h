// The simulated rig's camera models, built from the scene's options with the pipeline's
// models (the same code the pipeline calibrates and measures with): a Tsai viewport
// camera and an equidistant fisheye at each capture position.
#pragma once

#include <string>

#include <opencv2/core/mat.hpp>

#include "pipeline/calibration/tsai_camera.h"
#include "pipeline/map/fisheye_camera.h"
#include "sim/scene_options.h"

namespace omnilux {

// Tsai intrinsics in millimetres (f, κ1 per mm², dx = dy = pixel size, ncx = nfx =
// width), the image centre offset from the middle, posed by look-at with world +z up.
TsaiCamera sim_viewport_camera(const ViewportSimOptions& options);

// The fisheye at one capture position. Throws omnilux::Error (kNotFound) for a tag the
// options do not list.
FisheyeCamera sim_fisheye_camera(const FisheyeSimOptions& options, const std::string& tag);

// Vignetting factor 1 + a1ρ² + a2ρ⁴ + … at ρ = θ / (fov/2).
double sim_vignetting(const FisheyeSimOptions& options, double theta);

// The lens's relative response at each pixel centre (CV_32FC1): the paper's falloff
// (Eq. 12) times the vignetting inside the field of view, 0 outside it.
cv::Mat sim_fisheye_factor(const FisheyeCamera& camera, const FisheyeSimOptions& options);

}  // namespace omnilux
