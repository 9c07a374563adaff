// What the benchmarks measure a radiance map against: the truth of a synthetic room or
// of a simulated scene (its surfaces along any ray, its light, its lamps' corners, its
// room box, the irradiance on its table), and the map's errors against it:
//
//   room_size_rel         worst relative error of the room's width, depth and ceiling
//                         height above C1, each wall at the median of the stereo
//                         vertices nearest to it in truth
//   lamp_corner_rel       each lamp corner that both cameras see against the nearest map
//                         vertex, relative to its distance from C1 (worst and median)
//   table_irradiance_rel  mean relative error of the irradiance on the table (facing
//                         up), the map's field and the truth's summed alike
//                         (render/reference_irradiance.h), the map's radiance times a
//                         scale into the scene's units
//   clipped_flux_rel      the relative error of the light in FEV1's clipped pixels
//                         (luminance), their bound or estimate times the scale against
//                         the scene's radiance there
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "core/ray.h"
#include "pipeline/map/fisheye_camera.h"
#include "pipeline/map/radiance_map.h"
#include "render/radiance_field.h"
#include "sim/synthetic/map_synthetic.h"

namespace omnilux {
class SimRig;
}

namespace omnilux::bench {

struct MapTruth {
  std::string scene;
  std::function<Eigen::Vector3d(const Ray&)> hit;  // the true surface point along a ray (NaN: none)
  std::shared_ptr<const RadianceField> field;      // the true light
  std::vector<Eigen::Vector3d> lamp_corners;       // those both cameras see, within θ_max
  int lamp_corners_outshone = 0;  // ... left out: C1 sees them against a brighter surface
  Eigen::Vector3d room_min = Eigen::Vector3d::Zero(), room_max = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> table_points;       // on the table top, facing up, nothing right above
  std::vector<double> table_luminance;             // the true irradiance there (luminance)
};

// The synthetic room's truth (its lamp's corners, its checkered box, the table points
// about the origin).
MapTruth synthetic_map_truth(std::shared_ptr<const SyntheticRoom> room);

// A simulated scene's truth, the lamp corners those that `cam1` (at C1) and `cam2` both
// see within `theta_max_rad` of their axes, except those C1 sees outshone by their
// surroundings (less than twice as bright as the median around them). Keeps the rig
// alive.
MapTruth sim_map_truth(std::shared_ptr<const SimRig> rig, const FisheyeCamera& cam1, const FisheyeCamera& cam2,
                       double theta_max_rad);

// The scene's ideal HDR capture at `tag`: the radiance through the lens (falloff and
// vignetting), without noise. What a merged capture is put in the scene's units by.
cv::Mat ideal_capture(const SimRig& rig, const std::string& tag);

// The median ratio of `ideal` to `merged` (green) over the pixels within θ_max where
// both are positive: the fisheye's photometric calibration, which a lab does once.
// Throws omnilux::Error (kInvalidInput) when no pixel qualifies.
double merged_scale(const cv::Mat& merged, const cv::Mat& ideal, const FisheyeCamera& camera, double theta_max_rad);

double table_irradiance_rel(const RadianceMap& map, const MapTruth& truth, double scale);
// NaN when the map has no clipped pixel.
double clipped_flux_rel(const RadianceMap& map, const cv::Mat& ideal, double scale);
double room_size_rel(const RadianceMap& map, const MapTruth& truth, const Eigen::Vector3d& c1);

struct LampCornerError {
  double worst = 0, median = 0;  // NaN when the truth has no corner both cameras see
  // The worst of the corners more than kNearBaselineDeg off the C1–C2 baseline, seen
  // from C1 (radiance_map.h: two views give those no depth); NaN when none is.
  double worst_off_baseline = 0;
  int corners = 0;
  Eigen::Vector3d worst_corner_m = Eigen::Vector3d::Zero();  // the true corner of `worst`
};
LampCornerError lamp_corner_rel(const RadianceMap& map, const MapTruth& truth, const Eigen::Vector3d& c1,
                                const Eigen::Vector3d& c2);

}  // namespace omnilux::bench
