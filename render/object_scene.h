// The virtual objects in an Embree scene: what the viewport's rays hit, and what
// shadows the light arriving at a point (the paper's self-shadowing S and the objects'
// shadows on the table).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "core/ray.h"
#include "render/object_mesh.h"
#include "render/torrance_sparrow.h"

namespace omnilux {

struct ObjectHit {
  std::size_t object = 0;
  std::size_t triangle = 0;
  double t = 0;
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // shading normal, facing the ray's origin
};

inline constexpr double kConvexityCheckLimit = 5e7;

struct BoundingSphere {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double radius = 0;
};

class ObjectScene {
 public:
  // Throws omnilux::Error (kInvalidInput) for an object without triangles.
  explicit ObjectScene(std::vector<VirtualObject> objects);
  ~ObjectScene();
  ObjectScene(ObjectScene&&) noexcept;
  ObjectScene& operator=(ObjectScene&&) noexcept;

  const std::vector<VirtualObject>& objects() const { return objects_; }
  const TorranceSparrow& model(std::size_t object) const { return models_[object]; }
  const BoundingSphere& bounds(std::size_t object) const { return spheres_[object]; }
  // True when every vertex lies on or behind every face's plane (a convex closed mesh):
  // then no ray leaving a point of its surface above the tangent plane meets it again,
  // and self-shadowing needs no shadow ray. Meshes too large to check (faces × vertices
  // above kConvexityCheckLimit) count as not convex.
  bool convex(std::size_t object) const { return convex_[object]; }
  bool empty() const { return objects_.empty(); }

  std::optional<ObjectHit> intersect(const Ray& ray) const;
  // occluded[i] = 1 when an object lies on ray i between t_near and t_far[i].
  void occluded(std::span<const Ray> rays, double t_near, std::span<const float> t_far,
                std::span<std::uint8_t> occluded) const;

 private:
  struct Impl;
  std::vector<VirtualObject> objects_;
  std::vector<TorranceSparrow> models_;
  std::vector<BoundingSphere> spheres_;
  std::vector<bool> convex_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace omnilux
