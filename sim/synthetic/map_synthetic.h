// A synthetic room for the map's tests and benchmark: an axis-aligned box with checkered
// walls (a periodic texture: the hard case of stereo matching) and a rectangular
// ceiling lamp, rendered exactly into a fisheye camera (supersampled), with the truth
// (the room's surface) to check what the map builds against.
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "pipeline/map/fisheye_camera.h"
#include "pipeline/map/lens_falloff.h"

namespace omnilux {

struct SyntheticRoom {
  // Supersampling per pixel side: edges land at subpixel positions.
  int supersample = 3;

  Eigen::Vector3d min_m{-2.0, -1.6, -0.72};  // floor corner
  Eigen::Vector3d max_m{2.2, 1.5, 1.9};       // ceiling corner
  double cell_m = 0.25;                        // checker pitch
  // The lamp: a rectangle on the ceiling, [x0, x1] × [y0, y1].
  Eigen::Vector4d lamp_m{-0.45, 0.35, -0.15, 0.2};  // corners off the checker lines
  float lamp_radiance = 80.0f;

  // Distance along a ray to the room's surface (the camera must be inside).
  double hit_distance(const Ray& ray) const;
  // Radiance (B, G, R) at a point on the surface.
  cv::Vec3f radiance_at(const Eigen::Vector3d& p) const;
  // Distance of a point from the surface (0 on it).
  double surface_distance(const Eigen::Vector3d& p) const;
  std::vector<Eigen::Vector3d> lamp_corners() const;

  // The HDR image the camera records: radiance times the lens falloff's response, with
  // seeded Gaussian noise of `noise_rel` relative to each value.
  cv::Mat render(const FisheyeCamera& camera, const LensFalloff& falloff, double noise_rel, unsigned seed) const;
};

}  // namespace omnilux
