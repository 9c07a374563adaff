// A small wrapper of an Embree 3 scene of triangle meshes: build once, then cast single
// rays or streams of rays from any number of threads. The Embree headers stay in the
// .cpp file.
//
// Geometry ids are the ones add_triangle_mesh returns (dense, from 0); a hit reports the
// geometry id, the primitive (triangle) id within that mesh, the barycentrics (u, v) of
// the hit on that triangle (the hit point is (1-u-v)·v0 + u·v1 + v·v2) and the geometric
// normal v1-v0 × v2-v0 (unnormalised, the winding's side).
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <span>

#include <Eigen/Core>

#include "core/ray.h"

namespace omnilux {

struct TraceRay {
  Eigen::Vector3f origin = Eigen::Vector3f::Zero();
  Eigen::Vector3f direction = Eigen::Vector3f::UnitZ();  // need not be unit length; t is in its units
  float t_near = 0.0f;
  float t_far = std::numeric_limits<float>::infinity();

  // The segment [t_near, t_far] of a geometric ray (unit direction, so t is a distance).
  static TraceRay from(const Ray& ray, double t_near = 0.0, double t_far = std::numeric_limits<double>::infinity()) {
    return {ray.origin.cast<float>(), ray.direction.cast<float>(), static_cast<float>(t_near),
            static_cast<float>(t_far)};
  }
};

struct RayHit {
  static constexpr std::uint32_t kNoHit = std::numeric_limits<std::uint32_t>::max();

  float t = std::numeric_limits<float>::infinity();
  std::uint32_t geometry_id = kNoHit;
  std::uint32_t primitive_id = kNoHit;
  float u = 0.0f;  // barycentrics on the triangle
  float v = 0.0f;
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();  // geometric, unnormalised

  bool hit() const { return geometry_id != kNoHit; }
};

class EmbreeScene {
 public:
  // The Embree device is shared by every scene of the process and created on first use.
  EmbreeScene();
  ~EmbreeScene();
  EmbreeScene(EmbreeScene&&) noexcept;
  EmbreeScene& operator=(EmbreeScene&&) noexcept;
  EmbreeScene(const EmbreeScene&) = delete;
  EmbreeScene& operator=(const EmbreeScene&) = delete;

  // Adds a triangle mesh (indices into `vertices`) and returns its geometry id. Throws
  // omnilux::Error (kInvalidArgument) for an index out of range. Invalidates the commit.
  std::uint32_t add_triangle_mesh(std::span<const Eigen::Vector3f> vertices,
                                  std::span<const Eigen::Vector3i> triangles);

  // Disabled geometry is ignored by every query after the next commit.
  void set_enabled(std::uint32_t geometry_id, bool enabled);
  bool enabled(std::uint32_t geometry_id) const;

  // Builds the acceleration structure; required after adding or toggling geometry and
  // before any query. Throws omnilux::Error when Embree reports an error.
  void commit();
  bool committed() const;

  std::uint32_t geometry_count() const;
  std::uint32_t triangle_count(std::uint32_t geometry_id) const;

  // Queries are const and thread-safe after commit(); calling one before commit() is a
  // programming error (kInternal). `coherent` tells Embree the rays of a stream are
  // neighbours (a camera's pixel row), which it exploits.
  RayHit intersect(const TraceRay& ray) const;
  void intersect(std::span<const TraceRay> rays, std::span<RayHit> hits, bool coherent = false) const;
  // True when something lies on the ray strictly between t_near and t_far.
  bool occluded(const TraceRay& ray) const;
  // occluded[i] = 1 or 0 for each ray.
  void occluded(std::span<const TraceRay> rays, std::span<std::uint8_t> occluded, bool coherent = false) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace omnilux
