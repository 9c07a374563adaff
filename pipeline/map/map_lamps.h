// The lamps of the radiance map: each bright blob of FEV1 with triangulated points (its
// corners, its centroid) becomes a plane through them, and its pixels become that
// plane's triangles in the mesh (TriangleSource::kLamp). The lamps are most of the
// direct light: where a wrong match puts a Delaunay triangle across a lamp, the paper's
// texture would move the lamp's radiance onto it, closer to the table or further away;
// here the lamp keeps its pixels, a triangle behind it shows the radiance around the
// blob, and a triangle in front of a lamp (nearer C1 than the lamp along FEV1's rays, by
// more than kLampDepthSlack) is dropped.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/map/features.h"
#include "pipeline/map/radiance_map.h"
#include "pipeline/map/stereo.h"

namespace omnilux {

// Adds the lamps to a built mesh (after build_mesh, before texture_and_confidence):
// map.lamps, map.fev1_lamp, the lamp triangles and their stats. `features1` and
// `blob_labels1` (detect_features' labels) are FEV1's, `matches` the triangulated ones,
// `fev1_radiance` and `fev1_mask` the compensated FEV1 image. A blob with no
// triangulated point is left to the mesh (its light from where the mesh is, or from far
// away: the untriangulated_blobs warning).
void add_lamps(const std::vector<Feature>& features1, const std::vector<StereoPoint>& matches,
               const cv::Mat& blob_labels1, const cv::Mat& fev1_radiance, const cv::Mat& fev1_mask, RadianceMap& map,
               MapBuildStats& stats);

}  // namespace omnilux
