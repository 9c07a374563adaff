// The simulated scene as a radiance field (render/radiance_field.h): rays are cast with
// Embree into the scene's panels, and a hit takes the panel's true radiance there
// (emission and baked reflection, sim/panel.h); a back face or a ray that leaves the
// scene sees zero, as the simulator's cameras do. The calibration board is not on the
// table (the scene of the background frames the objects are composited into).
//
// With Light::kReflected the emitters' own emission is left out, so that a renderer
// which samples the emitters directly (sim/truth_lighting.h) does not count it twice.
#pragma once

#include "render/radiance_field.h"
#include "sim/sim_scene.h"

namespace omnilux {

class SimRadianceField : public RadianceField {
 public:
  enum class Light { kAll, kReflected };

  // Keeps a reference to `scene`, which must outlive the field.
  explicit SimRadianceField(const SimScene& scene, Light light = Light::kAll) : scene_(scene), light_(light) {}

  const SimScene& scene() const { return scene_; }

  // A hit's primitive is 2 · panel index + the panel's triangle (0 or 1).
  void intersect(std::span<const Ray> rays, std::span<FieldHit> hits) const override;
  void radiance(std::span<const FieldHit> hits, std::span<Eigen::Vector3f> radiance) const override;

 private:
  const SimScene& scene_;
  Light light_;
};

}  // namespace omnilux
