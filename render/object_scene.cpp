#include "render/object_scene.h"

#include <string>

#include <Eigen/Geometry>

#include "core/error.h"
#include "render/embree_scene.h"

namespace omnilux {
namespace {

bool is_convex(const TriangleMesh& mesh, double radius) {
  if (static_cast<double>(mesh.triangles.size()) * static_cast<double>(mesh.vertices.size()) > kConvexityCheckLimit) {
    return false;
  }
  // Tessellation round-off: a vertex this far (relative to the size) in front of a
  // face's plane still counts as behind it.
  constexpr double kTolerance = 1e-9;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d& a = mesh.vertices[t[0]];
    const Eigen::Vector3d normal = (mesh.vertices[t[1]] - a).cross(mesh.vertices[t[2]] - a);
    const double length = normal.norm();
    if (!(length > 0)) continue;
    const Eigen::Vector3d unit = normal / length;
    for (const Eigen::Vector3d& v : mesh.vertices) {
      if ((v - a).dot(unit) > kTolerance * radius) return false;
    }
  }
  return true;
}

}  // namespace

struct ObjectScene::Impl {
  EmbreeScene scene;
  std::vector<std::size_t> object_of_geometry;
};

ObjectScene::ObjectScene(std::vector<VirtualObject> objects) : objects_(std::move(objects)), impl_(std::make_unique<Impl>()) {
  for (std::size_t k = 0; k < objects_.size(); ++k) {
    const VirtualObject& o = objects_[k];
    if (o.mesh.triangles.empty()) throw Error(ErrorCode::kInvalidInput, "object '" + o.name + "' has no triangles");
    std::vector<Eigen::Vector3f> vertices;
    vertices.reserve(o.mesh.vertices.size());
    for (const auto& v : o.mesh.vertices) vertices.push_back(v.cast<float>());
    const std::uint32_t id = impl_->scene.add_triangle_mesh(vertices, o.mesh.triangles);
    impl_->object_of_geometry.resize(id + 1);
    impl_->object_of_geometry[id] = k;
    models_.emplace_back(o.material);
    BoundingSphere s;
    s.centre = 0.5 * (o.mesh.min_corner() + o.mesh.max_corner());
    for (const auto& v : o.mesh.vertices) s.radius = std::max(s.radius, (v - s.centre).norm());
    spheres_.push_back(s);
    convex_.push_back(is_convex(o.mesh, s.radius));
  }
  impl_->scene.commit();
}

ObjectScene::~ObjectScene() = default;
ObjectScene::ObjectScene(ObjectScene&&) noexcept = default;
ObjectScene& ObjectScene::operator=(ObjectScene&&) noexcept = default;

std::optional<ObjectHit> ObjectScene::intersect(const Ray& ray) const {
  if (objects_.empty()) return std::nullopt;
  const RayHit h = impl_->scene.intersect(TraceRay::from(ray));
  if (!h.hit()) return std::nullopt;
  ObjectHit out;
  out.object = impl_->object_of_geometry[h.geometry_id];
  out.triangle = h.primitive_id;
  out.t = h.t;
  out.point = ray.at(h.t);
  const TriangleMesh& mesh = objects_[out.object].mesh;
  out.normal = mesh.normal_at(out.triangle, h.u, h.v);
  // Seen from behind (an open mesh, or interpolated normals at a silhouette): the side
  // the ray sees.
  if (out.normal.dot(ray.direction) > 0) {
    const Eigen::Vector3d face = h.normal.cast<double>().normalized();
    out.normal = face.dot(ray.direction) < 0 ? face : -face;
  }
  return out;
}

void ObjectScene::occluded(std::span<const Ray> rays, double t_near, std::span<const float> t_far,
                           std::span<std::uint8_t> occluded) const {
  if (objects_.empty()) {
    std::fill(occluded.begin(), occluded.end(), 0);
    return;
  }
  constexpr std::size_t kChunk = 256;
  thread_local std::vector<TraceRay> trace;
  trace.resize(std::min(kChunk, rays.size()));
  for (std::size_t start = 0; start < rays.size(); start += kChunk) {
    const std::size_t n = std::min(kChunk, rays.size() - start);
    for (std::size_t i = 0; i < n; ++i) {
      trace[i] = TraceRay::from(rays[start + i], t_near, t_far[start + i]);
    }
    // The callers' rays leave one point: coherent.
    impl_->scene.occluded(std::span(trace.data(), n), occluded.subspan(start, n), true);
  }
}

}  // namespace omnilux
