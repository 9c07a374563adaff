// What a point in the room sees: the radiance arriving along a ray, from the first
// surface it meets, or from the distant environment when it meets none. The renderer
// shades virtual objects from any field: the measured radiance map (render/
// map_radiance_field.h), a distant environment map, or the simulated lab's true scene.
//
// Tracing is split in two so that the geometry can be cached: intersect() finds where
// each ray ends, radiance() looks up what leaves there. When only the radiance changes
// (a lamp switched off, the same mesh), cached hits are re-lit without tracing again.
// Both are const and thread-safe.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "core/ray.h"

namespace omnilux {

struct FieldHit {
  static constexpr std::uint32_t kDistant = std::numeric_limits<std::uint32_t>::max();

  Eigen::Vector3f direction = Eigen::Vector3f::UnitZ();  // of the ray, unit
  Eigen::Vector3f point = Eigen::Vector3f::Zero();      // where it ends (distant: origin + direction)
  float distance = std::numeric_limits<float>::infinity();  // metres; infinite for the distant environment
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();      // unit geometric normal there; zero when distant
  std::uint32_t primitive = kDistant;                    // the field's own surface element
  float u = 0, v = 0;                                    // barycentrics on it

  bool distant() const { return primitive == kDistant; }
};

// A bright patch seen at grazing incidence has an unstable area (1 / cos): the cosine
// is not taken below this.
inline constexpr double kMinPatchCos = 0.05;

// A piece of a field's bright surface (a lamp, a window) as a small area light.
struct SurfacePatch {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();      // on the surface
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();     // unit; zero for the distant environment
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  // towards a distant patch
  Eigen::Vector3d radiance = Eigen::Vector3d::Zero();   // R, G, B
  double size = 0;  // area (m²) of a surface patch, solid angle (sr) of a distant one
  // The bright region it belongs to (1, 2, ...: a lamp, a window; the map: FEV1's
  // connected pixels above the threshold); 0 when the field does not say.
  std::uint32_t group = 0;

  // The patch seen from `origin`: unit direction l, solid angle and distance (infinite
  // for a distant patch). False when it is at the origin.
  bool seen_from(const Eigen::Vector3d& origin, Eigen::Vector3d& l, double& omega, double& distance) const;
};

class RadianceField {
 public:
  virtual ~RadianceField() = default;

  // The parts of the field brighter than `threshold` (in some channel) as patches that
  // carry the flux as it was measured (the radiance map: FEV1's own pixels), or nullopt
  // when the field was not measured so and its bright parts are found by sampling it.
  virtual std::optional<std::vector<SurfacePatch>> bright_patches(float /*threshold*/) const { return std::nullopt; }

  virtual void intersect(std::span<const Ray> rays, std::span<FieldHit> hits) const = 0;
  // Linear RGB radiance leaving each hit towards the ray's origin.
  virtual void radiance(std::span<const FieldHit> hits, std::span<Eigen::Vector3f> radiance) const = 0;

  // intersect() then radiance().
  void trace(std::span<const Ray> rays, std::span<FieldHit> hits, std::span<Eigen::Vector3f> radiance) const;
};

class EmbreeScene;
struct RayHit;

// intersect() of a field whose surfaces are an Embree scene: each hit's primitive is
// primitive_of(the Embree hit); a ray that meets nothing is distant.
void intersect_embree(const EmbreeScene& scene, std::span<const Ray> rays, std::span<FieldHit> hits,
                      const std::function<std::uint32_t(const RayHit&)>& primitive_of);

}  // namespace omnilux
