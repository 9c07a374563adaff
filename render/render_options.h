// Options of the superimposition renderer: [render] in the config.
#pragma once

#include <array>

#include "core/enum_names.h"
#include "core/problem.h"

namespace omnilux {

// How an object's irradiance is summed (render/light_integrator.h).
enum class IrradianceMethod { kUniformDome, kImportance, kDistantEnvironment, kSh9 };
inline constexpr EnumNames<IrradianceMethod, 4> kIrradianceMethodNames{
    {{IrradianceMethod::kUniformDome, "uniform-dome"},
     {IrradianceMethod::kImportance, "importance"},
     {IrradianceMethod::kDistantEnvironment, "distant-env"},
     {IrradianceMethod::kSh9, "sh9"}}};
inline std::string_view method_name(IrradianceMethod method) { return name_of(kIrradianceMethodNames, method); }

struct RenderOptions {
  // Geodesic dome frequency ν: 10ν² + 2 nodes on the sphere. The paper's ~1048 nodes
  // in the hemisphere is ν = 14.
  int dome_frequency = 14;
  // When positive, the renderer picks the cheapest method and dome frequency whose
  // estimated relative irradiance error stays below this; 0 uses dome_frequency as is.
  double irradiance_rel_error = 0;
  // Without a budget: every object's method, at dome_frequency (sh9 only for matte
  // objects; the others keep the uniform dome). Importance by default: on the simulated
  // lab it is 9 dB closer to the truth over the objects than the paper's uniform dome at
  // the same ν, for twice the time. With a budget the budget chooses and this is unused.
  IrradianceMethod method = IrradianceMethod::kImportance;
  int edge_samples = 4;  // rays per viewport pixel on object edges (antialiasing)
  int threads = 0;       // worker threads for rendering; 0: all cores
  // Keep each full render's light transfer so that a change of the light's intensities
  // alone relights the layers without tracing (render/relight.h); costs memory.
  bool relight = true;
  // Shade a coarse lattice and take the pixels between lattice pixels that agree as
  // their mean (render/layer_renderer.h); false shades every pixel (a reference).
  bool lattice = true;
  // The table top {xmin, ymin, xmax, ymax} in the board's frame (metres): what the
  // objects' undersides see (render/table_patch.h). All zero: unbounded.
  std::array<double, 4> table_extent_m = {0, 0, 0, 0};

  bool operator==(const RenderOptions&) const = default;

  Problems validate() const;
};

// The rig's photometric calibration: [photometry] in the config.
struct PhotometryOptions {
  // R, G, B: the viewport's linear value per µs × gain of its frame, per unit of the
  // fisheye's merged radiance (itself per µs × gain) — what a photometric link measures on
  // a build with no clipped light (/status: the map's photometric_link.sensitivity).
  // Lets a build whose fisheye saturates even at its shortest exposure estimate the
  // clipped light's flux (render/photometric_link.h). Holds while the cameras, their
  // lenses' apertures and the fisheye's response stay. All zero: not calibrated.
  std::array<double, 3> sensitivity = {0, 0, 0};

  bool operator==(const PhotometryOptions&) const = default;
  bool calibrated() const { return sensitivity[0] > 0; }

  Problems validate() const;
};

}  // namespace omnilux
