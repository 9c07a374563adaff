// A small valid radiance map, for the harnesses that fuzz one file of a map's folder
// (or of a saved state) and keep the others valid.
#pragma once

#include "fuzz_input.h"
#include "pipeline/map/fisheye_camera.h"
#include "pipeline/map/radiance_map.h"
#include "pipeline/map/radiance_map_io.h"

namespace omnilux::fuzz {

inline RadianceMap small_radiance_map() {
  constexpr int kSide = 8;           // the fisheye image: small, but a real image
  constexpr double kFovDeg = 180;    // the rig's lenses
  RadianceMap map;
  map.vertices = {{0, 0, 1}, {1, 0, 1}, {0, 1, 1}};
  map.vertex_radiance_rgb = {{1, 1, 1}, {2, 2, 2}, {3, 3, 3}};
  map.triangles = {{0, 1, 2}};
  map.triangle_confidence = {0.5f};
  map.triangle_source = {TriangleSource::kStereo};
  const FisheyeIntrinsics lens = FisheyeIntrinsics::equidistant(kSide, kSide, kFovDeg);
  map.fev1 = FisheyeCamera(lens, CameraPose::from_config({-0.25, 0.3, 0.05}, {0, 0, 0}));
  map.fev2 = FisheyeCamera(lens, CameraPose::from_config({0.25, 0.3, 0.05}, {0, 0, 0}));
  map.fev1_radiance = cv::Mat(kSide, kSide, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5));
  map.fev1_mask = cv::Mat(kSide, kSide, CV_8UC1, cv::Scalar(255));
  return map;
}

// scratch_dir()/radiance_map, holding small_radiance_map() as save_radiance_map writes
// it; made on first use.
inline const std::filesystem::path& map_folder() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path d = scratch_dir() / "radiance_map";
    if (Status s = save_radiance_map(d, small_radiance_map()); !s.ok()) setup_failed(s.error().message);
    return d;
  }();
  return dir;
}

}  // namespace omnilux::fuzz
