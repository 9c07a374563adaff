// A radiance field that is all distant environment: an equirectangular map seen from
// infinitely far away, the same from every point (what image-based lighting assumes;
// here for light probes, tests, and the distant-environment approximation).
#pragma once

#include "render/environment_map.h"
#include "render/radiance_field.h"

namespace omnilux {

class EnvironmentField : public RadianceField {
 public:
  explicit EnvironmentField(EnvironmentMap map) : map_(std::move(map)) {}

  const EnvironmentMap& map() const { return map_; }

  void intersect(std::span<const Ray> rays, std::span<FieldHit> hits) const override;
  void radiance(std::span<const FieldHit> hits, std::span<Eigen::Vector3f> radiance) const override;

 private:
  EnvironmentMap map_;
};

}  // namespace omnilux
