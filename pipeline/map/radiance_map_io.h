// The radiance_map/ folder: what a map build leaves for the renderer, the probe and
// other tools.
//   mesh.ply   binary PLY (MeshLab, Blender): vertices with float x y z (metres, world),
//              8-bit red green blue (a tone-mapped preview) and float radiance_r/g/b
//              (linear); faces with vertex_indices, float confidence, uchar source
//              (0 stereo, 1 band, 2 ground)
//   fev1.exr   FEV1 compensated for the lens falloff (linear RGB) with a "mask" plane
//   map.json   format version, both cameras (intrinsics, position, rotation), the ground
//              height and the build statistics
#pragma once

#include <filesystem>

#include <nlohmann/json_fwd.hpp>

#include "core/result.h"
#include "pipeline/map/radiance_map.h"

namespace omnilux {

inline constexpr int kRadianceMapFormatVersion = 1;

// Writes the folder (created if missing). Fails with kIo naming the file.
Status save_radiance_map(const std::filesystem::path& dir, const RadianceMap& map);

// Reads a folder written by save_radiance_map. Fails with kNotFound for a missing file,
// kInvalidInput naming the file and the field for anything malformed.
Result<RadianceMap> load_radiance_map(const std::filesystem::path& dir);

// The build statistics as the map's JSON holds them (and the daemon's /status shows).
nlohmann::json stats_to_json(const MapBuildStats& stats);

nlohmann::json fisheye_camera_to_json(const FisheyeCamera& camera);
// The intrinsics part of that object (width, height, f_px, cx, cy, distortion; "model",
// when present, must be equidistant): also the form of a fisheye calibration file and of
// the simulator's truth. `source` names the file for messages.
Result<FisheyeIntrinsics> fisheye_intrinsics_from_json(const nlohmann::json& json, const std::string& source);
// `source` names the file for messages.
Result<FisheyeCamera> fisheye_camera_from_json(const nlohmann::json& json, const std::string& source);

}  // namespace omnilux
