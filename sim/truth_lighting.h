// The simulated lab's true light on the virtual objects: the layers (render/layers.h)
// rendered as the renderer renders them from a radiance map (render/layer_renderer.h:
// the same rays, edges, guard of E1), but with the light the simulated scene really
// sends, so that a composite can be measured against them (render/composite_metrics.h).
//
// Eq. 14 and Eq. 15 are integrals over the hemisphere; the truth evaluates them in two
// parts, each converged:
//   - the emitters (lamps, window panes, sky) by their area: a grid of stratum centres
//     every TruthOptions::emitter_spacing_m over each emitting rectangle, each an area
//     light seen from the point (direction, solid angle cos θe · dA / d²), with a shadow
//     ray against the scene (a lamp behind a real box does not light) and against the
//     virtual objects;
//   - the light the surfaces reflect (smooth: albedo × baked E / π) by a uniform dome of
//     TruthOptions::reflected_frequency nodes into SimRadianceField(kReflected).
// A uniform dome alone does not converge on this scene at any affordable frequency: the
// lab's strip lamps are 0.025 m wide, 0.011 rad seen from the table, less than the
// 0.017 rad between the nodes of a ν = 64 dome, so which nodes land on a lamp changes
// from point to point. Sampling the emitters by their area does not alias.
#pragma once

#include <array>
#include <optional>
#include <vector>

#include "pipeline/calibration/tsai_camera.h"
#include "render/geodesic_dome.h"
#include "render/layer_lighting.h"
#include "render/layer_renderer.h"
#include "render/object_mesh.h"
#include "render/render_options.h"
#include "sim/sim_radiance_field.h"
#include "sim/sim_scene.h"

namespace omnilux {

struct TruthOptions {
  // Stratum size on the emitters: the lab's lamps at 2.25 m above the table are then cut
  // into 0.013 rad pieces, finer than the narrowest specular lobe of the paper's
  // materials (σ = 0.05 rad) and than a penumbra step worth a code value.
  double emitter_spacing_m = 0.03;
  // At most this many strata along each edge of an emitting rectangle (an open sky).
  int max_strata_per_side = 64;
  // Dome of the reflected light: 0.035 rad between nodes, against walls whose light
  // varies over tens of centimetres at metres.
  int reflected_frequency = 32;
  // The exposure of the frame the layers are composited into, µs (sim/sim_bracket.h's
  // sim_live_exposure_us for a recording's live frames); 0: the scene's exposure_us.
  double viewport_exposure_us = 0;
};

class TruthLighting : public LayerLighting {
 public:
  // `scene` and `objects` must outlive it. Throws omnilux::Error (kInvalidArgument)
  // for options out of range.
  TruthLighting(const SimScene& scene, const ObjectScene& objects, const TruthOptions& options = {});

  // Eq. 14 at p, normal n, with the virtual objects' shadows when `shadowed`.
  Eigen::Vector3d irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, bool shadowed,
                             std::size_t* rays = nullptr) const;

  Eigen::Vector3d table_irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                   std::size_t* rays = nullptr, LightSplit* split = nullptr) const override;
  Eigen::Vector3d blocked_irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                     std::size_t* rays = nullptr, LightSplit* split = nullptr) const override;
  Eigen::Vector3d shade(const ObjectHit& hit, const Eigen::Vector3d& v, std::size_t* rays = nullptr, LightSplit* split = nullptr) const override;

  std::size_t emitter_samples() const { return samples_.size(); }

 private:
  struct EmitterSample {
    Eigen::Vector3d point;
    Eigen::Vector3d normal;    // unit, the side it shines to
    Eigen::Vector3d radiance;  // emitted, R, G, B
    double area = 0;           // m²
  };
  enum class Mode { kUnshadowed, kShadowed, kBlockedOnly };

  template <class Weight>
  Eigen::Vector3d gather(const Eigen::Vector3d& p, const Eigen::Vector3d& n, Mode mode, const Weight& weight,
                         std::size_t* rays) const;

  const SimScene& scene_;
  const ObjectScene& objects_;
  SimRadianceField reflected_;
  GeodesicDome dome_;
  std::vector<EmitterSample> samples_;
};

// The viewport's linear value per unit of scene radiance at an exposure (µs): exposure ·
// gain · sensitivity of the simulated viewport sensor (sim/sensor.h), R, G, B. Exact when
// the composite is linearised with the sensor's response (and its black level is 0).
std::array<float, 3> sim_viewport_scale(const SceneOptions& scene, double exposure_us);

// The layers of `objects` for `viewport` under the scene's true light, with the true
// photometric scale; only the pixels of `region` when given (render_layers). Throws
// omnilux::Error (kInvalidArgument) for invalid options.
struct TruthRender {
  Layers layers;
  RenderStats stats;
};
TruthRender render_truth_layers(const SimScene& scene, const TsaiCamera& viewport, std::vector<VirtualObject> objects,
                                const RenderOptions& options, const TruthOptions& truth = {},
                                const std::optional<cv::Rect>& region = std::nullopt);

}  // namespace omnilux
