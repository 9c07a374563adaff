// The geometry of the radiance map (the paper's Section III-B): a 2D Delaunay
// triangulation of the matched FEV1 feature pixels gives the connectivity of a mesh
// through the triangulated points; spikes are removed; a horizontal ground plane and a
// band from the mesh's boundary down to it close the model.
#pragma once

#include <vector>

#include "pipeline/map/features.h"
#include "pipeline/map/fisheye_camera.h"
#include "pipeline/map/map_options.h"
#include "pipeline/map/radiance_map.h"
#include "pipeline/map/stereo.h"

namespace omnilux {

// A vertex agrees with a neighbour when their distances from C1 differ by less than this
// factor; a vertex agreeing with fewer than kSpikeMinAgreement of its neighbours is a
// spike. A quarter keeps a lamp's corner (two lamp neighbours among six on the ceiling)
// and removes a lone mismatch or a pair of them.
inline constexpr double kSpikeDepthRatio = 1.25;
inline constexpr double kSpikeMinAgreement = 0.25;

// A stereo triangle whose vertices' distances from C1 differ by more than this factor
// spans an occlusion edge (a box on the table against the wall behind it): no surface
// is there, and a ray through the gap sees what FEV1 sees in its direction. A room's
// own surfaces meet at smaller ratios (ceiling overhead at 2.3 m, far wall foot at 4.5).
inline constexpr double kOcclusionEdgeRatio = 3.0;

// Radius of the ground disc when there are too few points for a mesh (metres): the map
// degrades to a floor under a distant environment.
inline constexpr double kFallbackGroundRadiusM = 10.0;

// Fills map.vertices, map.triangles and map.triangle_source (radiance and confidence
// are left to the texture stage) and the mesh counters of `stats`. `points` are the
// triangulated matches of `features1` (FEV1's features) seen from `camera1`.
void build_mesh(const std::vector<StereoPoint>& points, const std::vector<Feature>& features1,
                const FisheyeCamera& camera1, const MapOptions& options, RadianceMap& map, MapBuildStats& stats);

}  // namespace omnilux
