// Builds the radiance map from two HDR fisheye images taken at known poses: falloff
// compensation, features, stereo, mesh, radiance and confidence, timed per stage.
//
// Runs on the caller's thread. Throws omnilux::Error (kInvalidArgument) on images that
// do not fit their cameras; a scene with too little structure still gives a map (a
// ground plane under the distant environment) with a warning in its stats.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/features.h"
#include "pipeline/fisheye_camera.h"
#include "pipeline/lens_falloff.h"
#include "pipeline/map_options.h"
#include "pipeline/radiance_map.h"
#include "pipeline/stereo.h"

namespace omnilux {

// One capture: a merged HDR fisheye image (CV_32FC3, B, G, R, linear, before the falloff
// compensation) and the posed camera that took it.
struct FisheyeCapture {
  cv::Mat hdr;
  FisheyeCamera camera;
};

// What the stages saw, for debug images and the benchmark's accuracy figures.
struct MapBuildTrace {
  std::vector<Feature> features1;
  std::vector<Feature> features2;
  std::vector<StereoPoint> matches;  // all triangulated matches, before spike removal
  cv::Mat fev2_radiance;             // compensated FEV2 and its mask
  cv::Mat fev2_mask;
};

RadianceMap build_radiance_map(const FisheyeCapture& fev1, const FisheyeCapture& fev2, const MapOptions& options,
                               const LensFalloff& falloff, MapBuildTrace* trace = nullptr);

}  // namespace omnilux
