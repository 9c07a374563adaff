#include "render/map_radiance_field.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "pipeline/map/radiance_texture.h"
#include "render/embree_scene.h"

namespace omnilux {

struct MapRadianceField::Impl {
  EmbreeScene scene;
  std::uint32_t mesh_id = 0;
  std::optional<std::uint32_t> table_id;
  // FEV1's outermost valid radiance per azimuth bin about its axis (the band below its
  // horizon); unset where it has none or it is bright (kFillBrightFactor).
  std::vector<std::optional<Eigen::Vector3f>> horizon;
};

namespace {

// Azimuth bins of the horizon table: a few pixels of a 1024² image circle each.
constexpr int kHorizonBins = 1024;

std::vector<std::optional<Eigen::Vector3f>> horizon_table(const RadianceMap& map) {
  std::vector<std::optional<Eigen::Vector3f>> bins(kHorizonBins);
  if (!map.fev1) return bins;
  std::vector<double> lum;
  for (int k = 0; k < kHorizonBins; ++k) {
    // From behind the camera inward, to wherever that azimuth's image ends (a circle, or
    // the sensor's edge).
    bins[k] = map.fev1_edge_radiance(2 * std::numbers::pi * (k + 0.5) / kHorizonBins, std::numbers::pi);
    if (bins[k]) lum.push_back(luminance(*bins[k]));
  }
  if (lum.empty()) return bins;
  std::nth_element(lum.begin(), lum.begin() + static_cast<std::ptrdiff_t>(lum.size() / 2), lum.end());
  const double bright = kFillBrightFactor * lum[lum.size() / 2];
  for (auto& b : bins) {
    if (b && luminance(*b) > bright) b.reset();
  }
  return bins;
}

}  // namespace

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
  impl_->horizon = horizon_table(map_);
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
      // A reconstructed lamp sends its light from its place, not from far away.
      const Eigen::Vector3d direction = h.direction.cast<double>();
      const auto lamp = map_.fev1 ? map_.lamp_at(map_.fev1->pose().position_m + direction) : std::nullopt;
      radiance[i] = lamp ? map_.lamps[*lamp].background_rgb
                         : map_.environment_radiance(direction).value_or(Eigen::Vector3f::Zero());
      continue;
    }
    if (h.primitive == table_primitive()) {
      radiance[i] = table_->radiance_at(h.point.cast<double>());
      continue;
    }
    if (auto texture = map_.surface_radiance(h.point.cast<double>(), map_.triangle_source[h.primitive])) {
      radiance[i] = *texture;
      continue;
    }
    if (map_.triangle_source[h.primitive] == TriangleSource::kBand) {
      // Below FEV1's horizon: its last view of the wall in that column.
      if (const auto polar = map_.fev1_polar(h.point.cast<double>())) {
        const double turns = polar->x() / (2 * std::numbers::pi);
        const auto bin = static_cast<std::size_t>(std::floor((turns - std::floor(turns)) * kHorizonBins)) % kHorizonBins;
        if (const auto& v = impl_->horizon[bin]) {
          radiance[i] = *v;
          continue;
        }
      }
    }
    const Eigen::Vector3i& t = map_.triangles[h.primitive];
    radiance[i] = (1 - h.u - h.v) * map_.vertex_radiance_rgb[t[0]] + h.u * map_.vertex_radiance_rgb[t[1]] +
                  h.v * map_.vertex_radiance_rgb[t[2]];
  }
}

cv::Mat bright_region_labels(const RadianceMap& map, float threshold, int* count) {
  const cv::Mat& image = map.fev1_radiance;
  cv::Mat bright(image.size(), CV_8UC1, cv::Scalar(0));
  for (int y = 0; y < image.rows; ++y) {
    const cv::Vec3f* row = image.ptr<cv::Vec3f>(y);
    const std::uint8_t* valid = map.fev1_mask.ptr<std::uint8_t>(y);
    std::uint8_t* out = bright.ptr<std::uint8_t>(y);
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3f& v = row[x];
      if (valid[x] && std::max({v[0], v[1], v[2]}) > threshold) out[x] = 1;
    }
  }
  cv::Mat labels;
  const int n = cv::connectedComponents(bright, labels, 8, CV_32S);
  if (count) *count = n - 1;
  return labels;
}

std::optional<std::vector<SurfacePatch>> MapRadianceField::bright_patches(float threshold) const {
  if (!map_.fev1 || map_.fev1_radiance.empty()) return std::nullopt;
  const FisheyeCamera& camera = *map_.fev1;
  const cv::Mat& image = map_.fev1_radiance;
  const Eigen::Matrix3d& R = camera.pose().world_from_camera;
  const Eigen::Vector3d c1 = camera.pose().position_m;
  auto direction = [&](double x, double y) -> std::optional<Eigen::Vector3d> {
    const auto d = camera.unproject({x, y});
    if (!d) return std::nullopt;
    return R * *d;
  };
  // One pooled patch per block: flux-weighted radiance, area-weighted point and normal.
  struct Pool {
    Eigen::Vector3d flux = Eigen::Vector3d::Zero();  // Σ L · size
    Eigen::Vector3d point = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::Zero(), direction = Eigen::Vector3d::Zero();
    double size = 0;
    std::uint32_t group = 0;
  };
  const int block = std::max(1, kBrightPatchBlockPx * image.cols / 256);
  std::vector<Ray> rays;
  std::vector<Eigen::Vector3d> radiances;
  std::vector<double> solid_angles;
  std::vector<Pool> surface_pools, distant_pools;
  std::vector<std::uint16_t> lamp_of;  // per ray: 1 + the lamp owning its pixel, 0: none
  std::vector<std::uint32_t> group_of;  // per ray: its bright region
  const int bw = (image.cols + block - 1) / block;
  std::vector<std::size_t> block_of;
  int groups = 0;
  const cv::Mat labels = bright_region_labels(map_, threshold, &groups);
  for (int y = 0; y < image.rows; ++y) {
    const cv::Vec3f* row = image.ptr<cv::Vec3f>(y);
    const std::int32_t* label = labels.ptr<std::int32_t>(y);
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3f& v = row[x];
      if (label[x] == 0) continue;
      const auto d = direction(x, y);
      const auto dx0 = direction(x - 0.5, y), dx1 = direction(x + 0.5, y);
      const auto dy0 = direction(x, y - 0.5), dy1 = direction(x, y + 0.5);
      if (!d || !dx0 || !dx1 || !dy0 || !dy1) continue;
      // The pixel's solid angle: the parallelogram its edges span on the unit sphere.
      const Eigen::Vector3d across = *dx1 - *dx0, down = *dy1 - *dy0;
      const double omega = across.cross(down).norm();
      if (!(omega > 0)) continue;
      rays.push_back(Ray{c1, d->normalized()});
      radiances.emplace_back(v[2], v[1], v[0]);
      solid_angles.push_back(omega);
      block_of.push_back(static_cast<std::size_t>(y / block) * bw + x / block);
      lamp_of.push_back(map_.fev1_lamp.empty() ? std::uint16_t{0} : map_.fev1_lamp.at<std::uint16_t>(y, x));
      group_of.push_back(static_cast<std::uint32_t>(label[x]));
    }
  }
  std::vector<FieldHit> hits(rays.size());
  intersect(rays, hits);
  // A reconstructed lamp's pixels are on the lamp, whatever the mesh holds in front.
  for (std::size_t i = 0; i < rays.size(); ++i) {
    if (lamp_of[i] == 0) continue;
    const MapLamp& lamp = map_.lamps[lamp_of[i] - 1];
    const auto p = lamp.hit(rays[i].origin, rays[i].direction);
    if (!p) continue;
    FieldHit& h = hits[i];
    h.point = p->cast<float>();
    h.normal = lamp.normal.cast<float>();
    h.distance = static_cast<float>((*p - rays[i].origin).norm());
    if (h.distant()) h.primitive = 0;  // a surface now (its primitive is not looked up here)
  }
  // Pools per block, lamp and region: one lamp's pixels are pooled with no other
  // surface's, one region's with no other region's (each is relit on its own).
  std::map<std::size_t, int> surface_pool_of, distant_pool_of;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const FieldHit& h = hits[i];
    const bool distant = h.distant() || !std::isfinite(h.distance);
    std::vector<Pool>& pools = distant ? distant_pools : surface_pools;
    const std::size_t key = (block_of[i] * (std::size_t{1} << 16) + lamp_of[i]) * (std::size_t{1} << 24) + group_of[i];
    auto [it, fresh] = (distant ? distant_pool_of : surface_pool_of).try_emplace(key, static_cast<int>(pools.size()));
    if (fresh) pools.emplace_back();
    Pool& pool = pools[static_cast<std::size_t>(it->second)];
    pool.group = group_of[i];
    double size = solid_angles[i];
    if (!distant) {
      const Eigen::Vector3d normal = h.normal.cast<double>();
      // The area the pixel covers on the surface.
      const double cos_view = std::max(std::abs(normal.dot(rays[i].direction)), kMinPatchCos);
      size *= static_cast<double>(h.distance) * h.distance / cos_view;
      pool.point += size * h.point.cast<double>();
      pool.normal += size * (normal.dot(rays[i].direction) > 0 ? -normal : normal);
    } else {
      pool.direction += size * rays[i].direction;
    }
    pool.flux += size * radiances[i];
    pool.size += size;
  }
  std::vector<SurfacePatch> patches;
  patches.reserve(surface_pools.size() + distant_pools.size());
  for (const Pool& pool : surface_pools) {
    SurfacePatch p;
    p.point = pool.point / pool.size;
    p.normal = pool.normal.normalized();
    p.direction = (p.point - c1).normalized();
    p.radiance = pool.flux / pool.size;
    p.size = pool.size;
    p.group = pool.group;
    patches.push_back(p);
  }
  for (const Pool& pool : distant_pools) {
    SurfacePatch p;
    p.direction = pool.direction.normalized();
    p.radiance = pool.flux / pool.size;
    p.size = pool.size;
    p.group = pool.group;
    patches.push_back(p);
  }
  return patches;
}

}  // namespace omnilux
