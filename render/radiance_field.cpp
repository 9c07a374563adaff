#include "render/radiance_field.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "core/error.h"
#include "render/embree_scene.h"

namespace omnilux {

bool SurfacePatch::seen_from(const Eigen::Vector3d& origin, Eigen::Vector3d& l, double& omega, double& distance) const {
  if (normal.isZero()) {
    l = direction;
    omega = size;
    distance = std::numeric_limits<double>::infinity();
    return true;
  }
  const Eigen::Vector3d to = point - origin;
  distance = to.norm();
  if (!(distance > 0)) return false;
  l = to / distance;
  omega = size * std::max(std::abs(normal.dot(l)), kMinPatchCos) / (distance * distance);
  return true;
}

void RadianceField::trace(std::span<const Ray> rays, std::span<FieldHit> hits,
                          std::span<Eigen::Vector3f> radiance_out) const {
  if (hits.size() != rays.size() || radiance_out.size() != rays.size()) {
    throw Error(ErrorCode::kInvalidArgument, "RadianceField::trace: " + std::to_string(rays.size()) +
                                                 " rays for " + std::to_string(hits.size()) + " hits");
  }
  intersect(rays, hits);
  radiance(hits, radiance_out);
}

void intersect_embree(const EmbreeScene& scene, std::span<const Ray> rays, std::span<FieldHit> hits,
                      const std::function<std::uint32_t(const RayHit&)>& primitive_of) {
  constexpr std::size_t kChunk = 256;
  std::vector<TraceRay> trace(std::min(kChunk, rays.size()));
  std::vector<RayHit> found(trace.size());
  for (std::size_t start = 0; start < rays.size(); start += kChunk) {
    const std::size_t n = std::min(kChunk, rays.size() - start);
    for (std::size_t i = 0; i < n; ++i) trace[i] = TraceRay::from(rays[start + i]);
    scene.intersect(std::span(trace.data(), n), std::span(found.data(), n));
    for (std::size_t i = 0; i < n; ++i) {
      const Ray& ray = rays[start + i];
      const RayHit& h = found[i];
      FieldHit& out = hits[start + i];
      out = FieldHit{};
      out.direction = ray.direction.cast<float>();
      if (!h.hit()) {
        out.point = (ray.origin + ray.direction).cast<float>();
        continue;
      }
      out.distance = h.t;
      out.point = (ray.origin + static_cast<double>(h.t) * ray.direction).cast<float>();
      out.normal = h.normal.normalized();
      out.u = h.u;
      out.v = h.v;
      out.primitive = primitive_of(h);
    }
  }
}

}  // namespace omnilux
