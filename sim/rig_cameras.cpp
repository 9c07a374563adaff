#include "sim/rig_cameras.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <opencv2/core.hpp>

#include "core/error.h"
#include "pipeline/map/lens_falloff.h"

namespace omnilux {

TsaiCamera sim_viewport_camera(const ViewportSimOptions& o) {
  const Eigen::Vector3d position(o.position_m[0], o.position_m[1], o.position_m[2]);
  const Eigen::Vector3d target(o.look_at_m[0], o.look_at_m[1], o.look_at_m[2]);
  // look_at_camera gives the pose; the intrinsics are the sensor's, in millimetres.
  TsaiCamera camera = look_at_camera(position, target, Eigen::Vector3d::UnitZ(), 1.0, o.width, o.height);
  TsaiIntrinsics k = TsaiIntrinsics::from_sensor(o.width, o.width, o.pixel_size_mm[0], o.pixel_size_mm[1], o.width,
                                                 o.height);
  k.f = o.focal_mm;
  k.kappa1 = o.kappa1_per_mm2;
  k.sx = o.sx;
  k.cx += o.center_offset_px[0];
  k.cy += o.center_offset_px[1];
  camera.intrinsics = k;
  return camera;
}

FisheyeCamera sim_fisheye_camera(const FisheyeSimOptions& o, const std::string& tag) {
  const auto it = std::find_if(o.positions.begin(), o.positions.end(),
                               [&](const CapturePosition& p) { return p.tag == tag; });
  if (it == o.positions.end()) {
    throw Error(ErrorCode::kNotFound, "the scene has no fisheye capture position '" + tag + "'");
  }
  FisheyeIntrinsics k = FisheyeIntrinsics::equidistant(o.width, o.height, o.fov_deg);
  k.cx += o.center_offset_px[0];
  k.cy += o.center_offset_px[1];
  k.distortion = o.distortion;
  return FisheyeCamera(k, CameraPose::from_config(it->position_m, it->rotation_deg));
}

double sim_vignetting(const FisheyeSimOptions& o, double theta) {
  const double half_fov = o.fov_deg * std::numbers::pi / 360.0;
  const double rho2 = (theta / half_fov) * (theta / half_fov);
  double v = 1, power = 1;
  for (double a : o.vignetting) {
    power *= rho2;
    v += a * power;
  }
  return v;
}

cv::Mat sim_fisheye_factor(const FisheyeCamera& camera, const FisheyeSimOptions& o) {
  const double half_fov = o.fov_deg * std::numbers::pi / 360.0;
  cv::Mat factor(o.height, o.width, CV_32FC1);
  cv::parallel_for_(cv::Range(0, o.height), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      float* row = factor.ptr<float>(y);
      for (int x = 0; x < o.width; ++x) {
        const std::optional<double> theta = camera.theta_of_pixel(Eigen::Vector2d(x, y));
        row[x] = theta && *theta <= half_fov
                     ? static_cast<float>(std::max(0.0, sato1999_falloff(*theta)) * sim_vignetting(o, *theta))
                     : 0.0f;
      }
    }
  });
  return factor;
}

}  // namespace omnilux
