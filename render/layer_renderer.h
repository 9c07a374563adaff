// Renders the layers (render/layers.h) for the viewport camera: per pixel, a ray through
// the calibrated Tsai camera either hits a virtual object (shaded by Eq. 15) or the
// table plane z = 0 (whose shadow ratio is E2/E1, Eqs. 16–17).
//
// Edges are antialiased: a pixel whose neighbours disagree about what the centre ray
// hits (which object, or none) is resampled with edge_samples rays over its area, so
// coverage is fractional there and rims do not fringe. The shadow ratio is computed as
// 1 - blocked / E1: the blocked part traces only the dome nodes inside the objects'
// bounding cones, and E1, which the objects do not change and which varies slowly over
// the table, is traced on a coarse grid (e1_grid_step) and interpolated.
#pragma once

#include <algorithm>
#include <cstdint>
#include <memory>
#include <optional>
#include <stop_token>
#include <string>

#include "pipeline/calibration/tsai_camera.h"
#include "pipeline/map/radiance_map.h"
#include "render/layers.h"
#include "render/light_integrator.h"
#include "render/method_choice.h"
#include "render/render_options.h"
#include "render/table_patch.h"

namespace omnilux {

// E1 is traced on a grid of kE1GridCells cells across the image's width (at least
// kMinE1GridStep pixels a cell) and interpolated bilinearly: it varies with the view's
// scale of the table, not with its pixels.
inline constexpr int kE1GridCells = 40;
inline constexpr int kMinE1GridStep = 8;
inline int e1_grid_step(int width) { return std::max(kMinE1GridStep, width / kE1GridCells); }
// Below this fraction of the largest E1 over the table, the shadow ratio is 1: E1 → 0
// (a table point that sees no light) has no shadow to cast.
inline constexpr double kMinRelativeE1 = 1e-6;
// The pixels of a coarse lattice are shaded (render/light_transfer.h: kLatticeStep); a
// pixel of a finer one between lattice pixels that agree (their ratios within
// kLatticeRatioSpread, their radiances within kLatticeRadianceSpread of the largest) and
// see what it sees, whole, is their mean. Soft shadows and matte shading are smooth at
// that scale; an edge, a penumbra's hard side or a highlight is shaded pixel by pixel.
inline constexpr double kLatticeRatioSpread = 2e-2;
inline constexpr double kLatticeRadianceSpread = 1e-2;
// A table sample whose blocked part is below this fraction of its E1 keeps no light
// transfer (a tenth of the shadow ratio Layers::update_bounds composites).
inline constexpr double kMinTransferRatio = 1e-4;

// Rays and time of one part of the render. Time is summed over the threads (CPU
// seconds), so the parts add up to about threads × the render's wall time.
struct RenderPartStats {
  std::size_t rays = 0;
  std::size_t samples = 0;  // pixels (or grid nodes) the part shaded
  double cpu_seconds = 0;
};

struct RenderStats {
  std::size_t rays = 0;            // field and shadow rays traced
  std::size_t object_pixels = 0;   // pixels with coverage > 0
  std::size_t edge_pixels = 0;     // resampled for antialiasing
  std::size_t lattice_mean_pixels = 0;  // the mean of their lattice neighbours
  double seconds = 0;
  // render_viewport: before the pixels, the wall time of building the field, choosing
  // the methods, measuring the light basis and tracing each object's view.
  double setup_seconds = 0;
  // The parts: what each pixel's centre ray hits, E1 on the grid, the objects' shading,
  // the table's blocked part.
  RenderPartStats classify, e1_grid, objects, table;
};

// Renders the layers of `objects` lit by `lighting` (a LightIntegrator over a radiance
// field, or the simulator's truth) for `viewport`, whose intrinsics give the image
// size. photometric_scale is left at 1; the bounds are set. Runs options.threads
// threads (0: all cores) and returns when done. With `region`, only its pixels are
// shaded (the others keep no object and a ratio of 1): for a reference rendered where
// another render found something.
// A stop requested on `stop` ends the render within a row per thread: it throws
// omnilux::Error (kCancelled).
// With `transfer` (the lighting must have a basis), each pixel's and grid node's sums
// split over the basis are kept there (render/light_transfer.h), for relight().
class LightTransfer;
Layers render_layers(const LayerLighting& lighting, const ObjectScene& objects, const TsaiCamera& viewport,
                     const RenderOptions& options, RenderStats* stats = nullptr,
                     const std::optional<cv::Rect>& region = std::nullopt, const std::stop_token& stop = {},
                     LightTransfer* transfer = nullptr);

// The ratio of Eq. 17 per channel with its guard: 1 where e1 is at or below `floor`.
Eigen::Vector3d shadow_ratio(const Eigen::Vector3d& e1, const Eigen::Vector3d& blocked, double floor);

// The viewport's layers from a radiance map: the daemon's and `omnilux composite`'s
// entry point. Builds the map's radiance field and the objects' scene, picks the methods
// by the error budget (render/method_choice.h), and renders. Throws omnilux::Error
// (kInvalidArgument) for invalid options, as the steps it calls do for bad input.
struct ViewportRender {
  Layers layers;
  RenderStats stats;
  MethodChoice choice;
  // With options.relight: what relight() needs to relight these layers (render/relight.h).
  std::shared_ptr<const LightTransfer> transfer;
};
// `table`: the table top the objects' undersides see (render/table_patch.h); without
// it, they see what the map holds below the horizon. `stop` cancels as for render_layers.
ViewportRender render_viewport(const RadianceMap& map, const TsaiCamera& viewport,
                               std::vector<VirtualObject> objects, const RenderOptions& options,
                               const std::optional<TablePatch>& table = std::nullopt,
                               const std::stop_token& stop = {});

}  // namespace omnilux
