// Debug images of a map build: both fisheye images, the features and matches drawn on them, and
// the mesh's wireframe over FEV1, tone-mapped to 8-bit BGR (pipeline/hdr/hdr_preview) for a person to look at.
#pragma once

#include <filesystem>

#include <opencv2/core.hpp>

#include "pipeline/map/map_builder.h"

namespace omnilux {

struct MapDebugImages {
  cv::Mat fev1;       // FEV1, tone-mapped
  cv::Mat fev2;
  cv::Mat features1;  // FEV1 with its features (corners green, blob points red) and matches (yellow)
  cv::Mat features2;
  cv::Mat wireframe;  // FEV1 with the stereo mesh's edges
};

MapDebugImages draw_map_debug(const RadianceMap& map, const MapBuildTrace& trace);

// Writes the images that are not empty into `dir` as debug_*.png; throws omnilux::Error
// (kIo, naming the file) when one cannot be written.
void write_map_debug(const std::filesystem::path& dir, const MapDebugImages& images);
// The images write_map_debug left in `dir`. They are for a person, not for the method: a
// file that is missing or does not read as an image is left empty.
MapDebugImages read_map_debug(const std::filesystem::path& dir);

}  // namespace omnilux
