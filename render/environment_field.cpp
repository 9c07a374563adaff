#include "render/environment_field.h"

namespace omnilux {

void EnvironmentField::intersect(std::span<const Ray> rays, std::span<FieldHit> hits) const {
  for (std::size_t i = 0; i < rays.size(); ++i) {
    FieldHit& h = hits[i];
    h = FieldHit{};
    h.direction = rays[i].direction.cast<float>();
    h.point = (rays[i].origin + rays[i].direction).cast<float>();
  }
}

void EnvironmentField::radiance(std::span<const FieldHit> hits, std::span<Eigen::Vector3f> radiance) const {
  for (std::size_t i = 0; i < hits.size(); ++i) radiance[i] = map_.radiance(hits[i].direction.cast<double>());
}

}  // namespace omnilux
