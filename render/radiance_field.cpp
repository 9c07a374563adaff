#include "render/radiance_field.h"

#include <string>

#include "core/error.h"

namespace omnilux {

void RadianceField::trace(std::span<const Ray> rays, std::span<FieldHit> hits,
                          std::span<Eigen::Vector3f> radiance_out) const {
  if (hits.size() != rays.size() || radiance_out.size() != rays.size()) {
    throw Error(ErrorCode::kInvalidArgument, "RadianceField::trace: " + std::to_string(rays.size()) +
                                                 " rays for " + std::to_string(hits.size()) + " hits");
  }
  intersect(rays, hits);
  radiance(hits, radiance_out);
}

}  // namespace omnilux
