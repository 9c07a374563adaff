#include "render/map_radiance_field.h"

#include <vector>

#include "render/embree_scene.h"

namespace omnilux {

struct MapRadianceField::Impl {
  EmbreeScene scene;
  std::uint32_t mesh_id = 0;
  std::optional<std::uint32_t> table_id;
};

MapRadianceField::MapRadianceField(const RadianceMap& map, std::optional<TablePatch> table)
    : map_(map), table_(std::move(table)), impl_(std::make_unique<Impl>()) {
  map_.check_consistent();
  std::vector<Eigen::Vector3f> vertices;
  vertices.reserve(map_.vertices.size());
  for (const auto& v : map_.vertices) vertices.push_back(v.cast<float>());
  impl_->mesh_id = impl_->scene.add_triangle_mesh(vertices, map_.triangles);
  if (table_) {
    const Eigen::Vector2d& a = table_->min_m;
    const Eigen::Vector2d& b = table_->max_m;
    const std::vector<Eigen::Vector3f> corners = {
        Eigen::Vector3f(a.x(), a.y(), 0), Eigen::Vector3f(b.x(), a.y(), 0), Eigen::Vector3f(b.x(), b.y(), 0),
        Eigen::Vector3f(a.x(), b.y(), 0)};
    const std::vector<Eigen::Vector3i> quad = {Eigen::Vector3i(0, 1, 2), Eigen::Vector3i(0, 2, 3)};
    impl_->table_id = impl_->scene.add_triangle_mesh(corners, quad);
  }
  impl_->scene.commit();
}

MapRadianceField::~MapRadianceField() = default;

void MapRadianceField::intersect(std::span<const Ray> rays, std::span<FieldHit> hits) const {
  intersect_embree(impl_->scene, rays, hits, [this](const RayHit& h) {
    return h.geometry_id == impl_->mesh_id ? h.primitive_id : table_primitive();
  });
}

void MapRadianceField::radiance(std::span<const FieldHit> hits, std::span<Eigen::Vector3f> radiance) const {
  for (std::size_t i = 0; i < hits.size(); ++i) {
    const FieldHit& h = hits[i];
    if (h.distant()) {
      radiance[i] = map_.environment_radiance(h.direction.cast<double>()).value_or(Eigen::Vector3f::Zero());
      continue;
    }
    if (h.primitive == table_primitive()) {
      radiance[i] = table_->radiance_at(h.point.cast<double>());
      continue;
    }
    if (auto texture = map_.radiance_at(h.point.cast<double>())) {
      radiance[i] = *texture;
      continue;
    }
    const Eigen::Vector3i& t = map_.triangles[h.primitive];
    radiance[i] = (1 - h.u - h.v) * map_.vertex_radiance_rgb[t[0]] + h.u * map_.vertex_radiance_rgb[t[1]] +
                  h.v * map_.vertex_radiance_rgb[t[2]];
  }
}

}  // namespace omnilux
