// Relighting from cached transfer: a light that changes only in intensity (a lamp
// switched off, daylight dimming) re-shades the layers without tracing a ray.
//
// The layers are linear in the map's radiance: each object pixel's radiance (Eq. 15), each
// table pixel's blocked part and each E1 grid node (Eq. 17) is a sum of weights times
// the radiance the field sends. A full render that keeps the transfer splits every such
// sum over a light basis (LightBasis):
//   - the bright components: the map's bright regions (FEV1's connected pixels above
//     the importance threshold: a lamp, a window), one each, carried by their patches;
//   - the dim components: the rest of the field, binned by the direction of the surface
//     it leaves, seen from the objects' centroid, to the nodes of a geodesic dome of
//     kRelightDimFrequency (ν = 2: 42 bins), and the table top the objects' undersides
//     see.
// A new map is projected on that basis: a bright component's scale is its pixels' new
// radiance over their old (same FEV1 pixels), a dim component's the new radiance over
// the old along the probe rays from the objects' centres that land in it. The relit
// pixel is Σ_k scale_k · transfer_k, the shadow ratio 1 − blocked / E1 of the relit sums.
//
// It holds while the geometry holds: relight() refuses (kUnsupported, with the reason)
// when the fisheye poses moved, when the new map's stereo points leave the old map's
// surfaces (a moved object, a moved wall), or when the new map has bright pixels outside
// the old bright regions (a new lamp, a moved one). The daemon then falls back to the full
// render; meanwhile the relit layers are published with their estimated error.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <stop_token>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/result.h"
#include "pipeline/map/radiance_map.h"
#include "render/layers.h"
#include "render/table_patch.h"

namespace omnilux {

// The dim components' direction bins: nodes of a geodesic dome of this frequency.
inline constexpr int kRelightDimFrequency = 2;
// More bright regions than this (a speckled field, not lamps and windows) and no
// transfer is kept: each region is a component of every object pixel's transfer.
inline constexpr int kMaxBrightRegions = 1000;
// The probe rays from each object's centre: a dome of this frequency.
inline constexpr int kRelightProbeFrequency = 16;
// Geometry check: a stereo point of the new map that lies more than this fraction of
// its distance from C1 off the old map's surface (along the ray from C1) counts as
// moved; more than kRelightMaxMovedShare of them moved, and the transfer no longer
// holds. Meshes of one room under two lights differ by their features, not by their
// surfaces, but a mesh interpolates a surface between its features, so a share of the
// points of an unchanged room always moves by this measure (a lamp switched off takes
// its own points, and the mesh across it changes); a moved object or wall moves more.
inline constexpr double kRelightMovedDistance = 0.1;
inline constexpr double kRelightMaxMovedShare = 0.15;
// Geometry check: the new map's bright flux outside the old bright regions (dilated by
// kRelightBrightDilationPx) over the old bright flux; above this, a new light.
inline constexpr double kRelightMaxNewBrightShare = 0.02;
inline constexpr int kRelightBrightDilationPx = 3;
// Geometry check: the fisheye poses may move this much (metres, radians) and the
// transfer hold.
inline constexpr double kRelightMaxPoseShiftM = 1e-3;
inline constexpr double kRelightMaxPoseTurnRad = 1e-3;

// Everything a full render keeps to relight: per pixel the transfer of its object
// radiance and blocked part, per E1 grid node its transfer, the basis, and the old map's
// radiance along the probes and over the bright regions. Immutable once built.
class LightTransfer;

struct RelightResult {
  Layers layers;  // photometric_scale 1, bounds set, as render_layers leaves them
  // The estimated relative error of the relit radiance: the probes' new radiance
  // against their old radiance times their component's scale, weighted by the light
  // each carries (0: the new map is exactly a rescaled old one).
  double estimated_rel_error = 0;
  // The scale of each component, R, G, B (bright components first).
  std::vector<Eigen::Vector3d> scales;
  double moved_share = 0;       // the geometry check's figures
  double new_bright_share = 0;
  double seconds = 0;
};

// Relights `transfer` with `map` (and the table top under the new light, when the full
// render had one). kUnsupported naming the reason when the geometry no longer holds (see
// above); kCancelled when `stop` is requested.
Result<RelightResult> relight(const LightTransfer& transfer, const RadianceMap& map,
                              const std::optional<TablePatch>& table, const std::stop_token& stop = {});

// Its size in memory, bytes, and its component count.
std::size_t transfer_memory_bytes(const LightTransfer& transfer);
std::size_t transfer_components(const LightTransfer& transfer);

}  // namespace omnilux
