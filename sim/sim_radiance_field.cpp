#include "sim/sim_radiance_field.h"

#include <vector>

namespace omnilux {

void SimRadianceField::intersect(std::span<const Ray> rays, std::span<FieldHit> hits) const {
  intersect_embree(scene_.geometry(), rays, hits, [](const RayHit& h) { return 2 * h.geometry_id + h.primitive_id; });
}

void SimRadianceField::radiance(std::span<const FieldHit> hits, std::span<Eigen::Vector3f> radiance) const {
  const std::vector<Panel>& panels = scene_.panels();
  for (std::size_t i = 0; i < hits.size(); ++i) {
    const FieldHit& h = hits[i];
    radiance[i] = Eigen::Vector3f::Zero();
    if (h.distant()) continue;
    const Panel& panel = panels[h.primitive / 2];
    if (h.direction.cast<double>().dot(panel.normal()) >= 0) continue;  // its back
    const Eigen::Vector2d uv = panel_uv(static_cast<int>(h.primitive % 2), h.u, h.v);
    radiance[i] = light_ == Light::kAll ? panel.radiance(uv.x(), uv.y()) : panel.reflected(uv.x(), uv.y());
  }
}

}  // namespace omnilux
