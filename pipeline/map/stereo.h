// Omni-directional stereo (the paper's Section III-A): rays L1(t) = C1 + t·v1 and
// L2(s) = C2 + s·v2 through the features of FEV1 and FEV2, matched by their distance of
// closest approach (Eqs. 5–6) and triangulated at its midpoint.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "core/ray.h"
#include "pipeline/map/features.h"
#include "pipeline/map/fisheye_camera.h"
#include "pipeline/map/map_options.h"
#include "pipeline/map/radiance_map.h"

namespace omnilux {

// |v1 × v2|² below this and the rays are parallel for Eqs. 5–6 (the denominator): t and
// s are not defined. 1e-18 is (1e-9 rad)², a thousand times finer than any match test.
inline constexpr double kParallelSin2 = 1e-18;

struct ClosestApproach {
  double t = 0;         // parameter of the closest point on L1 (Eq. 5)
  double s = 0;         // ... on L2 (Eq. 6)
  double distance = 0;  // |L1(t) − L2(s)|; for parallel rays the distance of the lines
  double sin2 = 0;      // |v1 × v2|²
  bool parallel = false;  // sin2 < kParallelSin2: t and s are 0, not the answer
  Eigen::Vector3d midpoint = Eigen::Vector3d::Zero();  // (L1(t) + L2(s)) / 2
};

// Unit directions expected.
ClosestApproach closest_approach(const Ray& l1, const Ray& l2);

// Which rule decided a match.
enum class MatchRule {
  kUnique,        // the FEV1 feature's only candidate (shared: the most alike feature keeps it)
  kDepthPrior,    // a lamp's feature: the candidate at the depth of the surface around it
  kNearestPixel,  // the paper's rule: the FEV2 feature nearest in pixel coordinates
  kMutualBest,    // each is the other's closest ray
  kRadiance,      // the most similar radiance
};

struct StereoPoint {
  int feature1 = -1;  // index into FEV1's features
  int feature2 = -1;  // ... FEV2's
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  // world, midpoint of closest approach
  double parallax_rad = 0;    // angle between the two rays
  double ray_distance_m = 0;  // their closest-approach distance
  double range1_m = 0;        // t: distance from C1
  double range2_m = 0;        // s: distance from C2
  MatchRule rule = MatchRule::kUnique;
};

// Matches FEV1's features to FEV2's and triangulates them. A pair is a candidate when
// both closest points lie in front of their cameras (t > 0, s > 0) within
// stereo_angle_tol_deg of both rays as seen from their centres; ambiguities go to the
// rules of MatchRule in that order, each only when it is decisive. A winner whose rays
// are nearly parallel (parallax below min_parallax_deg) is not triangulated: it counts
// as rejected_parallel (the distant environment covers it). Fills the matching
// counters of `stats`. Pairs of different kinds (a blob corner and a corner) or of
// very different radiance never match. Deterministic.
//
// A lamp's features (blob corners and centroids) are matched after the others: lamps
// hang on a ceiling or a wall, so among a lamp feature's candidates the one at the depth
// the surface around it has (the matched plain corners near it in FEV1) wins when it is
// decisive, before the pixel rule, which a row of identical lamps along the baseline
// defeats (each corner meets every other lamp's corner on its epipolar plane). Then all
// of one FEV1 lamp's features keep only the matches into the FEV2 lamp most of them
// chose.
std::vector<StereoPoint> match_and_triangulate(const std::vector<Feature>& features1, const FisheyeCamera& camera1,
                                               const std::vector<Feature>& features2, const FisheyeCamera& camera2,
                                               const MapOptions& options, MapBuildStats& stats);

}  // namespace omnilux
