// Debug images of a map build: features and matches drawn on both fisheye images, and
// the mesh's wireframe over FEV1, tone-mapped to 8-bit BGR (pipeline/hdr/hdr_preview) for a person to look at.
#pragma once

#include <opencv2/core.hpp>

#include "pipeline/map/map_builder.h"

namespace omnilux {

struct MapDebugImages {
  cv::Mat features1;  // FEV1 with its features (corners green, blob points red) and matches (yellow)
  cv::Mat features2;
  cv::Mat wireframe;  // FEV1 with the stereo mesh's edges
};

MapDebugImages draw_map_debug(const RadianceMap& map, const MapBuildTrace& trace);

}  // namespace omnilux
