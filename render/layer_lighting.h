// What the layer renderer (render/layer_renderer.h) asks of the light: the shadow
// ratio's two irradiances on the table and the shading of object points. The light
// integrator (render/light_integrator.h) answers from a radiance field over a dome; the
// simulator's truth (sim/truth_lighting.h) answers from the simulated scene's known
// emitters and surfaces. Implementations are const and thread-safe: the renderer calls
// them from its worker threads.
#pragma once

#include <cstddef>

#include <Eigen/Core>

#include "render/light_basis.h"
#include "render/object_scene.h"

namespace omnilux {

class LayerLighting {
 public:
  virtual ~LayerLighting() = default;

  // E1 of Eq. 17: the irradiance at table point p (unit normal n) without the objects.
  // Each adds the rays it traced to *rays, and with a `split` (sized to basis()->size()
  // and zeroed) adds each light component's part of the sum to it.
  virtual Eigen::Vector3d table_irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                           std::size_t* rays = nullptr, LightSplit* split = nullptr) const = 0;
  // E1 - E2: the part of E1 the virtual objects block.
  virtual Eigen::Vector3d blocked_irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                             std::size_t* rays = nullptr, LightSplit* split = nullptr) const = 0;
  // Eq. 15: the radiance an object's surface point sends towards v (unit, towards the
  // viewer), with the objects' shadows.
  virtual Eigen::Vector3d shade(const ObjectHit& hit, const Eigen::Vector3d& v, std::size_t* rays = nullptr,
                                LightSplit* split = nullptr) const = 0;
  // The basis a split is over; null: this lighting does not split its sums.
  virtual const LightBasis* basis() const { return nullptr; }
};

}  // namespace omnilux
