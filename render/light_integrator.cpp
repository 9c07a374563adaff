#include "render/light_integrator.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <atomic>
#include <exception>
#include <map>
#include <mutex>
#include <thread>
#include <numbers>

#include "core/error.h"

namespace omnilux {
namespace {

bool is_matte(const Material& m) { return m.ks == std::array<double, 3>{0, 0, 0}; }

// The per-channel weight of irradiance: cos θ.
struct CosineWeight {
  const Eigen::Vector3d& n;
  Eigen::Vector3d operator()(const Eigen::Vector3d& l) const { return Eigen::Vector3d::Constant(std::max(0.0, n.dot(l))); }
};

// The field seen from `origin` at every node of `dome`, and the importance threshold of
// that view: kBrightFactor times its mean radiance (infinite for a black view).
struct DomeView {
  std::vector<FieldHit> hits;
  std::vector<Eigen::Vector3f> radiance;
  float bright_threshold = std::numeric_limits<float>::infinity();
};

DomeView view_from(const RadianceField& field, const GeodesicDome& dome, const Eigen::Vector3d& origin) {
  DomeView view;
  std::vector<Ray> rays(dome.size());
  view.hits.resize(dome.size());
  view.radiance.resize(dome.size());
  for (std::size_t i = 0; i < dome.size(); ++i) rays[i] = Ray{origin, dome.directions()[i]};
  field.trace(rays, view.hits, view.radiance);
  double mean = 0;
  for (std::size_t i = 0; i < dome.size(); ++i) mean += view.radiance[i].maxCoeff() * dome.solid_angles()[i];
  mean /= 4 * std::numbers::pi;
  if (mean > 0) view.bright_threshold = static_cast<float>(kBrightFactor * mean);
  return view;
}

// The cube map of normals of Centre::dim_irradiance: per face (±x, ±y, ±z) a grid of
// (kNormalCells + 2)² samples at face coordinates -1 - 1/N ... 1 + 1/N (cell centres and
// a border beyond the face's edge, on the neighbouring faces' directions).
constexpr int kCubeSide = kNormalCells + 2;
constexpr std::size_t kCubeSamples = 6 * kCubeSide * kCubeSide;

Eigen::Vector3d cube_direction(int face, int i, int j) {
  const int axis = face / 2, u_axis = (axis + 1) % 3, v_axis = (axis + 2) % 3;
  Eigen::Vector3d d;
  d[axis] = face % 2 ? -1.0 : 1.0;
  d[u_axis] = -1 + 2 * (i - 0.5) / kNormalCells;
  d[v_axis] = -1 + 2 * (j - 0.5) / kNormalCells;
  return d.normalized();
}

// The four samples around unit direction d and their bilinear weights.
struct CubeLookup {
  std::array<std::size_t, 4> index;
  std::array<double, 4> weight;
};

CubeLookup cube_lookup(const Eigen::Vector3d& d) {
  const Eigen::Vector3d a = d.cwiseAbs();
  int axis = 0;
  if (a.y() > a[axis]) axis = 1;
  if (a.z() > a[axis]) axis = 2;
  const int face = 2 * axis + (d[axis] < 0 ? 1 : 0);
  const int u_axis = (axis + 1) % 3, v_axis = (axis + 2) % 3;
  const double m = a[axis] > 0 ? a[axis] : 1.0;
  const double fu = std::clamp((d[u_axis] / m + 1) * kNormalCells / 2 + 0.5, 0.0, kNormalCells + 1.0);
  const double fv = std::clamp((d[v_axis] / m + 1) * kNormalCells / 2 + 0.5, 0.0, kNormalCells + 1.0);
  const int i0 = std::min(static_cast<int>(fu), kNormalCells), j0 = std::min(static_cast<int>(fv), kNormalCells);
  const double au = fu - i0, av = fv - j0;
  auto at = [&](int i, int j) { return (static_cast<std::size_t>(face) * kCubeSide + j) * kCubeSide + i; };
  return {{at(i0, j0), at(i0 + 1, j0), at(i0, j0 + 1), at(i0 + 1, j0 + 1)},
          {(1 - au) * (1 - av), au * (1 - av), (1 - au) * av, au * av}};
}

}  // namespace

float importance_threshold(const RadianceField& field, const Eigen::Vector3d& origin) {
  return view_from(field, GeodesicDome(kImportanceBrightFrequency), origin).bright_threshold;
}

std::vector<Eigen::Vector3d> importance_irradiance(const RadianceField& field, std::span<const Eigen::Vector3d> points,
                                                  const Eigen::Vector3d& n) {
  std::vector<Eigen::Vector3d> out;
  if (points.empty()) return out;
  const GeodesicDome dome(kImportanceBrightFrequency);
  // One threshold and one set of patches for all the points (the first point's view
  // decides): each point's sum splits its light at the same level, so it stays whole.
  std::optional<float> threshold;
  std::optional<std::vector<SurfacePatch>> patches;
  for (const Eigen::Vector3d& p : points) {
    const Eigen::Vector3d origin = p + kRayOffsetM * n;
    const DomeView view = view_from(field, dome, origin);
    if (!threshold) {
      threshold = view.bright_threshold;
      if (std::isfinite(*threshold)) patches = field.bright_patches(*threshold);
    }
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < dome.size(); ++i) {
      const double cos_theta = dome.directions()[i].dot(n);
      if (cos_theta <= 0 || (patches && view.radiance[i].maxCoeff() > *threshold)) continue;
      e += view.radiance[i].cast<double>() * (cos_theta * dome.solid_angles()[i]);
    }
    if (patches) {
      for (const SurfacePatch& s : *patches) {
        Eigen::Vector3d l;
        double omega, distance;
        if (!s.seen_from(origin, l, omega, distance)) continue;
        const double cos_theta = l.dot(n);
        if (cos_theta > 0) e += s.radiance * (cos_theta * omega);
      }
    }
    out.push_back(e);
  }
  return out;
}

// The uniform dome from the object's centre c: the radiance, its SH9 and, with a basis,
// each node's component. Returns the dome's hits.
std::vector<FieldHit> LightIntegrator::view_on_dome(const Eigen::Vector3d& c, Centre& centre) const {
  std::vector<Ray> rays(dome_.size());
  std::vector<FieldHit> hits(dome_.size());
  for (std::size_t i = 0; i < dome_.size(); ++i) rays[i] = Ray{c, dome_.directions()[i]};
  centre.radiance.resize(dome_.size());
  // The field from the centre sees through the object itself: the field holds only
  // the real room.
  field_.trace(rays, hits, centre.radiance);
  for (std::size_t i = 0; i < dome_.size(); ++i) {
    centre.sh9.accumulate(dome_.directions()[i], centre.radiance[i].cast<double>(), dome_.solid_angles()[i]);
  }
  if (basis_) {
    centre.node_component.resize(dome_.size());
    centre.sh9_parts.assign(basis_->size(), Sh9{});
    for (std::size_t i = 0; i < dome_.size(); ++i) {
      centre.node_component[i] = basis_->of_hit(hits[i]);
      centre.sh9_parts[centre.node_component[i]].accumulate(dome_.directions()[i], centre.radiance[i].cast<double>(),
                                                            dome_.solid_angles()[i]);
    }
  }
  return hits;
}

// The bright patches from c: the field's own when it has them (the map: FEV1's pixels,
// flux as measured), else the bright nodes of the bright dome; each in its lobe-dome
// cluster and its shadow cluster (one per cluster and component).
void LightIntegrator::find_bright_patches(const Eigen::Vector3d& c, const GeodesicDome& fine, Centre& centre) const {
  const DomeView view = view_from(field_, fine, c);
  const std::vector<FieldHit>& fine_hits = view.hits;
  const std::vector<Eigen::Vector3f>& fine_radiance = view.radiance;
  centre.bright_threshold = basis_ ? basis_->bright_threshold() : view.bright_threshold;
  const GeodesicDome& lobe = *lobe_dome_;
  std::map<std::pair<std::uint32_t, std::uint16_t>, std::uint32_t> shadow_cluster_of;
  auto add_patch = [&](BrightPatch b) {
    double best = -2;
    for (std::size_t j = 0; j < lobe.size(); ++j) {
      const double d = lobe.directions()[j].dot(b.direction);
      if (d > best) best = d, b.cluster = static_cast<std::uint32_t>(j);
    }
    b.component = basis_ ? basis_->of_patch(b) : std::uint16_t{0};
    const auto [it, fresh] = shadow_cluster_of.try_emplace({b.cluster, b.component}, centre.shadow_clusters);
    if (fresh) ++centre.shadow_clusters;
    b.shadow_cluster = it->second;
    centre.bright.push_back(b);
  };
  if (const auto measured = field_.bright_patches(centre.bright_threshold)) {
    centre.measured_patches = true;
    for (const SurfacePatch& s : *measured) {
      BrightPatch b;
      b.radiance = s.radiance;
      b.size = s.size;
      b.group = s.group;
      if (s.normal.isZero()) {
        b.direction = s.direction;
      } else {
        b.point = s.point;
        b.normal = s.normal;
        b.direction = (s.point - c).normalized();
      }
      add_patch(b);
    }
    return;
  }
  for (std::size_t i = 0; i < fine.size(); ++i) {
    if (!(fine_radiance[i].maxCoeff() > centre.bright_threshold)) continue;
    BrightPatch b;
    b.radiance = fine_radiance[i].cast<double>();
    b.direction = fine.directions()[i];
    const FieldHit& h = fine_hits[i];
    if (h.distant() || !std::isfinite(h.distance)) {
      b.size = fine.solid_angles()[i];
    } else {
      b.point = h.point.cast<double>();
      b.normal = h.normal.cast<double>();
      const double cos_c = std::max(std::abs(b.normal.dot(b.direction)), kMinPatchCos);
      b.size = fine.solid_angles()[i] * static_cast<double>(h.distance) * h.distance / cos_c;
    }
    add_patch(b);
  }
}

// The cull cells: the patches sorted into runs of one cell each.
void LightIntegrator::Centre::sort_into_cull_cells() {
  const GeodesicDome cull(kCullFrequency);
  std::vector<std::uint32_t> cell(bright.size());
  for (std::size_t i = 0; i < bright.size(); ++i) {
    double best = -2;
    for (std::size_t j = 0; j < cull.size(); ++j) {
      const double d = cull.directions()[j].dot(bright[i].direction);
      if (d > best) best = d, cell[i] = static_cast<std::uint32_t>(j);
    }
    // Distant patches in cells of their own.
    if (bright[i].normal.isZero()) cell[i] += static_cast<std::uint32_t>(cull.size());
  }
  std::vector<std::size_t> order(bright.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return cell[a] < cell[b]; });
  std::vector<BrightPatch> sorted;
  sorted.reserve(order.size());
  for (std::size_t i : order) sorted.push_back(bright[i]);
  bright = std::move(sorted);
  for (std::size_t i = 0; i < order.size();) {
    std::size_t j = i;
    while (j < order.size() && cell[order[j]] == cell[order[i]]) ++j;
    Centre::CullCell c;
    c.begin = static_cast<std::uint32_t>(i);
    c.end = static_cast<std::uint32_t>(j);
    c.distant = bright[i].normal.isZero();
    if (c.distant) {
      Eigen::Vector3d axis = Eigen::Vector3d::Zero();
      for (std::size_t k = i; k < j; ++k) axis += bright[k].direction;
      c.centre = axis.normalized();
      double cos_min = 1;
      for (std::size_t k = i; k < j; ++k) {
        // A distant patch spans about the radius of a disc of its solid angle.
        const double half = std::sqrt(bright[k].size / std::numbers::pi);
        cos_min = std::min(cos_min, std::cos(std::acos(std::clamp(c.centre.dot(bright[k].direction), -1.0, 1.0)) + half));
      }
      c.radius = std::sqrt(std::max(0.0, 1 - cos_min * cos_min));
      if (cos_min < 0) c.radius = 2;  // wider than a hemisphere: always tested
    } else {
      for (std::size_t k = i; k < j; ++k) c.centre += bright[k].point;
      c.centre /= static_cast<double>(j - i);
      for (std::size_t k = i; k < j; ++k) {
        // A patch reaches about the radius of a disc of its area.
        const double reach = std::sqrt(bright[k].size / std::numbers::pi);
        c.radius = std::max(c.radius, (bright[k].point - c.centre).norm() + reach);
      }
    }
    cull_cells.push_back(c);
    i = j;
  }
}

// The pooled clusters of the patches of each shadow cluster, seen from c.
void LightIntegrator::Centre::pool_clusters(const Eigen::Vector3d& c) {
  by_cluster.resize(bright.size());
  for (std::size_t i = 0; i < bright.size(); ++i) by_cluster[i] = static_cast<std::uint32_t>(i);
  std::stable_sort(by_cluster.begin(), by_cluster.end(), [&](std::uint32_t a, std::uint32_t b) {
    return bright[a].shadow_cluster < bright[b].shadow_cluster;
  });
  for (std::size_t i = 0; i < by_cluster.size();) {
    std::size_t j = i;
    const std::uint32_t id = bright[by_cluster[i]].shadow_cluster;
    while (j < by_cluster.size() && bright[by_cluster[j]].shadow_cluster == id) ++j;
    Centre::PooledCluster cluster;
    cluster.begin = static_cast<std::uint32_t>(i);
    cluster.end = static_cast<std::uint32_t>(j);
    BrightPatch& pool = cluster.pooled;
    const BrightPatch& first = bright[by_cluster[i]];
    pool.cluster = first.cluster;
    pool.component = first.component;
    pool.shadow_cluster = first.shadow_cluster;
    pool.group = first.group;
    Eigen::Vector3d flux = Eigen::Vector3d::Zero();
    bool distant = true;
    for (std::size_t k = i; k < j; ++k) {
      const BrightPatch& b = bright[by_cluster[k]];
      flux += b.radiance * b.size;
      pool.size += b.size;
      if (!b.normal.isZero()) {
        distant = false;
        pool.point += b.size * b.point;
        pool.normal += b.size * b.normal;
      }
      pool.direction += b.size * b.direction;
    }
    if (pool.size > 0) pool.radiance = flux / pool.size;
    pool.direction.normalize();
    // A cluster of distant and surface patches both (rare) is left unpooled.
    bool mixed = false;
    for (std::size_t k = i; k < j; ++k) mixed |= bright[by_cluster[k]].normal.isZero() != distant;
    if (!distant && pool.size > 0) {
      pool.point /= pool.size;
      pool.normal.normalize();
      pool.direction = (pool.point - c).normalized();
    }
    double min_cos = 1;
    for (std::size_t k = i; k < j; ++k) {
      const BrightPatch& b = bright[by_cluster[k]];
      min_cos = std::min(min_cos, b.direction.dot(pool.direction));
      // A patch's solid angle at a point goes with its own normal: patches that face
      // apart (a cluster over two surfaces, or grazing ones) are not one patch.
      if (!distant && !(b.normal.dot(pool.normal) >= kPooledNormalCos)) mixed = true;
    }
    cluster.sin_reach = mixed || !(pool.size > 0) ? 2.0 : std::sqrt(std::max(0.0, 1 - min_cos * min_cos));
    pooled.push_back(cluster);
    i = j;
  }
}

// The dim rest from c on the dim dome (bright nodes zeroed), with each node's component.
void LightIntegrator::view_dim_rest(const Eigen::Vector3d& c, Centre& centre) const {
  const GeodesicDome& dim = *dim_dome_;
  std::vector<Ray> dim_rays(dim.size());
  std::vector<FieldHit> dim_hits(dim.size());
  std::vector<Eigen::Vector3f> dim_radiance(dim.size());
  for (std::size_t i = 0; i < dim.size(); ++i) dim_rays[i] = Ray{c, dim.directions()[i]};
  field_.trace(dim_rays, dim_hits, dim_radiance);
  centre.fine_dim.resize(dim.size());
  for (std::size_t i = 0; i < dim.size(); ++i) {
    centre.fine_dim[i] =
        dim_radiance[i].maxCoeff() > centre.bright_threshold ? Eigen::Vector3f::Zero() : dim_radiance[i];
  }
  if (basis_) {
    centre.fine_component.resize(dim.size());
    for (std::size_t i = 0; i < dim.size(); ++i) centre.fine_component[i] = basis_->of_hit(dim_hits[i]);
  }
}

// The dim rest's irradiance by normal, on the cube map (per component with `parts`).
void LightIntegrator::Centre::tabulate_dim_irradiance(const GeodesicDome& dim, std::size_t parts) {
  dim_irradiance.assign(kCubeSamples, Eigen::Vector3f::Zero());
  dim_irradiance_parts.assign(kCubeSamples * parts * 3, 0.0f);
  std::vector<std::uint32_t> lit;
  for (std::size_t i = 0; i < dim.size(); ++i) {
    if (!fine_dim[i].isZero()) lit.push_back(static_cast<std::uint32_t>(i));
  }
  for (int face = 0; face < 6; ++face) {
    for (int j = 0; j < kCubeSide; ++j) {
      for (int i = 0; i < kCubeSide; ++i) {
        const Eigen::Vector3d normal = cube_direction(face, i, j);
        const std::size_t cell = (static_cast<std::size_t>(face) * kCubeSide + j) * kCubeSide + i;
        Eigen::Vector3d e = Eigen::Vector3d::Zero();
        float* part = parts ? &dim_irradiance_parts[cell * parts * 3] : nullptr;
        for (std::uint32_t node : lit) {
          const double cos_theta = dim.directions()[node].dot(normal);
          if (cos_theta <= 0) continue;
          const Eigen::Vector3d value = fine_dim[node].cast<double>() * (cos_theta * dim.solid_angles()[node]);
          e += value;
          if (part) {
            float* p = part + 3 * fine_component[node];
            for (int c = 0; c < 3; ++c) p[c] += static_cast<float>(value[c]);
          }
        }
        dim_irradiance[cell] = e.cast<float>();
      }
    }
  }
}

// One object's view of the field: the uniform dome, and for kImportance the bright
// patches, their cells and clusters, the dim rest and its table.
void LightIntegrator::build_centre(std::size_t k, const std::optional<GeodesicDome>& bright_dome) {
  const Eigen::Vector3d c = objects_.bounds(k).centre;
  Centre& centre = centre_[k];
  const std::vector<FieldHit> hits = view_on_dome(c, centre);
  if (methods_[k] != IrradianceMethod::kImportance) return;
  find_bright_patches(c, *bright_dome, centre);
  centre.sort_into_cull_cells();
  centre.pool_clusters(c);
  view_dim_rest(c, centre);
  centre.tabulate_dim_irradiance(*dim_dome_, basis_ ? basis_->size() : 0);
  centre.coarse_dim.resize(dome_.size());
  centre.coarse_distance.resize(dome_.size());
  for (std::size_t i = 0; i < dome_.size(); ++i) {
    centre.coarse_distance[i] = hits[i].distant() ? std::numeric_limits<float>::infinity() : hits[i].distance;
    centre.coarse_dim[i] =
        centre.radiance[i].maxCoeff() > centre.bright_threshold ? Eigen::Vector3f::Zero() : centre.radiance[i];
  }
}

LightIntegrator::LightIntegrator(const RadianceField& field, const ObjectScene& objects, int dome_frequency,
                                 std::vector<IrradianceMethod> methods, const LightBasis* basis)
    : field_(field), objects_(objects), dome_(dome_frequency), methods_(std::move(methods)), basis_(basis) {
  if (methods_.size() != objects_.objects().size()) {
    throw Error(ErrorCode::kInvalidArgument, "LightIntegrator: one method per object");
  }
  std::optional<GeodesicDome> bright_dome;
  if (std::find(methods_.begin(), methods_.end(), IrradianceMethod::kImportance) != methods_.end()) {
    bright_dome.emplace(kImportanceBrightFrequency);
    dim_dome_.emplace(kImportanceDimFrequency);
    lobe_dome_.emplace(kImportanceLobeFrequency);
  }
  for (std::size_t k = 0; k < methods_.size(); ++k) per_object_.push_back(make_method(methods_[k], k));
  centre_.resize(methods_.size());
  // Each object's view of the field, on its own thread: they share only the field.
  const std::size_t threads =
      std::min<std::size_t>(methods_.size(), std::max(1u, std::thread::hardware_concurrency()));
  std::atomic<std::size_t> next{0};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto work = [&] {
    for (std::size_t k = next++; k < methods_.size(); k = next++) {
      try {
        build_centre(k, bright_dome);
      } catch (...) {
        const std::lock_guard lock(failure_mutex);
        if (!failure) failure = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  for (std::size_t t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
  for (std::size_t k = 0; k < centre_.size(); ++k) {
    if (centre_[k].measured_patches) {
      table_object_ = k;
      break;
    }
  }
}

void LightIntegrator::trace_nodes(const GeodesicDome& dome, const Eigen::Vector3d& p,
                                  const std::vector<std::uint32_t>& nodes, bool shadowed,
                                  std::vector<Eigen::Vector3f>& radiance, std::vector<std::uint8_t>& blocked,
                                  std::size_t* rays, std::vector<std::uint16_t>* components) const {
  thread_local std::vector<Ray> ray_buffer;
  thread_local std::vector<FieldHit> hit_buffer;
  thread_local std::vector<float> t_far;
  ray_buffer.resize(nodes.size());
  hit_buffer.resize(nodes.size());
  radiance.resize(nodes.size());
  blocked.assign(nodes.size(), 0);
  for (std::size_t i = 0; i < nodes.size(); ++i) ray_buffer[i] = Ray{p, dome.directions()[nodes[i]]};
  field_.trace(ray_buffer, hit_buffer, radiance);
  if (rays) *rays += nodes.size();
  if (components) {
    components->resize(nodes.size());
    for (std::size_t i = 0; i < nodes.size(); ++i) (*components)[i] = basis_->of_hit(hit_buffer[i]);
  }
  if (!shadowed || objects_.empty()) return;
  t_far.resize(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) t_far[i] = hit_buffer[i].distance;
  objects_.occluded(ray_buffer, 0.0, t_far, blocked);
  if (rays) *rays += nodes.size();
}

std::vector<LightIntegrator::Cone> LightIntegrator::object_cones(const Eigen::Vector3d& origin, double margin,
                                                                 std::optional<std::size_t> on_object) const {
  std::vector<Cone> cones;
  for (std::size_t k = 0; k < objects_.objects().size(); ++k) {
    if (on_object == k && objects_.convex(k)) continue;
    const BoundingSphere& s = objects_.bounds(k);
    const Eigen::Vector3d to = s.centre - origin;
    const double d = to.norm();
    if (d <= s.radius) {
      cones.push_back({Eigen::Vector3d::UnitZ(), -1.0});  // inside the sphere: every direction may be blocked
      continue;
    }
    const double half = std::asin(s.radius / d) + margin;
    cones.push_back({to / d, half >= std::numbers::pi ? -1.0 : std::cos(half)});
  }
  return cones;
}

Eigen::Vector3d LightIntegrator::irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, bool shadowed,
                                            std::size_t* rays, LightSplit* split) const {
  const std::vector<std::uint32_t> nodes = dome_.hemisphere(n);
  thread_local std::vector<Eigen::Vector3f> radiance;
  thread_local std::vector<std::uint8_t> blocked;
  thread_local std::vector<std::uint16_t> components;
  trace_nodes(dome_, p + kRayOffsetM * n, nodes, shadowed, radiance, blocked, rays, split ? &components : nullptr);
  Eigen::Vector3d e = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    if (blocked[i]) continue;
    const Eigen::Vector3d v =
        radiance[i].cast<double>() * (dome_.directions()[nodes[i]].dot(n) * dome_.solid_angles()[nodes[i]]);
    e += v;
    if (split) split->add(components[i], v);
  }
  return e;
}

// A point of importance_sum: where its rays start, what may block them, what its
// parts skip, and the sum they add to in turn (with `split`, by component too).
struct LightIntegrator::ImportancePoint {
  const Centre& centre;
  std::size_t object;
  Eigen::Vector3d origin;
  Eigen::Vector3d n;
  bool shadows;
  std::vector<Cone> cones;        // the objects', widened by a dome cell
  std::vector<Cone> patch_cones;  // a patch is one direction: no dome cell's margin
  const std::optional<Cone>& skip;
  LightSplit* split;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();

  bool in_cones(const Eigen::Vector3d& d) const {
    return std::any_of(cones.begin(), cones.end(), [&](const Cone& c) { return c.contains(d); });
  }
  bool in_patch_cones(const Eigen::Vector3d& d) const {
    return std::any_of(patch_cones.begin(), patch_cones.end(), [&](const Cone& c) { return c.contains(d); });
  }
  bool skipped(const Eigen::Vector3d& d) const { return skip && skip->contains(d); }
  void add(std::uint16_t component, const Eigen::Vector3d& value) {
    sum += value;
    if (split) split->add(component, value);
  }
};

// 1. The bright patches, reprojected to p; one shadow ray per cluster of patches where
// an object may block them (towards the cluster's first patch).
template <class Weight>
void LightIntegrator::add_bright_patches(ImportancePoint& at, const Weight& weight, const std::optional<Cone>& exact,
                                         std::size_t* rays) const {
  const Centre& centre = at.centre;
  const Eigen::Vector3d& n = at.n;
  thread_local std::vector<Ray> shadow_rays;
  thread_local std::vector<float> shadow_far;
  thread_local std::vector<Eigen::Vector3d> shadow_value;
  thread_local std::vector<std::uint16_t> shadow_component;
  thread_local std::vector<std::uint8_t> occluded;
  thread_local std::vector<int> slot_of_cluster;
  shadow_rays.clear();
  shadow_far.clear();
  shadow_value.clear();
  shadow_component.clear();
  slot_of_cluster.assign(centre.shadow_clusters, -1);
  auto take_patch = [&](const BrightPatch& b) {
    Eigen::Vector3d l;
    double omega, distance;
    if (!b.seen_from(at.origin, l, omega, distance)) return;
    if (l.dot(n) <= 0) return;  // inside the lobe too: its traced nodes leave the bright part out
    const Eigen::Vector3d value = weight(l).cwiseProduct(b.radiance) * omega;
    if (at.shadows && at.in_patch_cones(l)) {
      int& slot = slot_of_cluster[b.shadow_cluster];
      if (slot < 0) {
        slot = static_cast<int>(shadow_rays.size());
        shadow_rays.push_back(Ray{at.origin, l});
        shadow_far.push_back(static_cast<float>(distance));
        shadow_value.push_back(Eigen::Vector3d::Zero());
        shadow_component.push_back(b.component);
      }
      shadow_value[slot] += value;
    } else {
      at.add(b.component, value);
    }
  };
  // Where the weight is not smooth over a cluster — the specular lobe (`exact`, widened
  // by the cluster's own reach), the horizon of n, an object's cone edge — its patches
  // one by one; elsewhere the pooled cluster.
  for (const Centre::PooledCluster& cluster : centre.pooled) {
    const BrightPatch& pool = cluster.pooled;
    bool one_by_one = cluster.sin_reach >= kMaxPooledReach;
    if (!one_by_one) {
      const double cos_reach = std::sqrt(1 - cluster.sin_reach * cluster.sin_reach);
      const Eigen::Vector3d& u = pool.direction;
      if (exact && exact->meets(u, cluster.sin_reach, cos_reach)) one_by_one = true;
      // Straddling the horizon: |u · n| within the reach.
      if (std::abs(u.dot(n)) <= cluster.sin_reach) one_by_one = true;
      if (at.shadows) {
        for (const Cone& cone : at.patch_cones) {
          if (cone.meets(u, cluster.sin_reach, cos_reach) && !cone.contains_all(u, cluster.sin_reach, cos_reach)) {
            one_by_one = true;
          }
        }
      }
    }
    if (one_by_one) {
      for (std::uint32_t k = cluster.begin; k < cluster.end; ++k) take_patch(centre.bright[centre.by_cluster[k]]);
    } else {
      take_patch(pool);
    }
  }
  if (shadow_rays.empty()) return;
  occluded.resize(shadow_rays.size());
  objects_.occluded(shadow_rays, 0.0, shadow_far, occluded);
  if (rays) *rays += shadow_rays.size();
  for (std::size_t i = 0; i < shadow_rays.size(); ++i) {
    if (!occluded[i]) at.add(shadow_component[i], shadow_value[i]);
  }
}

// 2. The dim rest from the centre, on the fine dome (no ray).
template <class Weight>
void LightIntegrator::add_dim_rest(ImportancePoint& at, const Weight& weight, const std::optional<Cone>& exact,
                                   const TorranceSparrow* model, const Eigen::Vector3d& v) const {
  const Centre& centre = at.centre;
  const GeodesicDome& fine = *dim_dome_;
  const Eigen::Vector3d& n = at.n;
  LightSplit* split = at.split;
  if (model && n.dot(v) > 0) {
    // Its diffuse part from the irradiance table, less what the skipped lobe holds (the
    // traced lobe has it); its specular part over the lobe's nodes.
    const Material& material = model->material();
    const Eigen::Vector3d kd_pi = Eigen::Vector3d(material.kd[0], material.kd[1], material.kd[2]) / std::numbers::pi;
    const Eigen::Vector3d ks(material.ks[0], material.ks[1], material.ks[2]);
    const CubeLookup cube = cube_lookup(n);
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    for (int k = 0; k < 4; ++k) e += cube.weight[k] * centre.dim_irradiance[cube.index[k]].cast<double>();
    at.sum += kd_pi.cwiseProduct(e);
    if (split) {
      const std::size_t parts = basis_->size();
      for (std::size_t c = 0; c < parts; ++c) {
        Eigen::Vector3d part = Eigen::Vector3d::Zero();
        for (int k = 0; k < 4; ++k) {
          const float* p = &centre.dim_irradiance_parts[(cube.index[k] * parts + c) * 3];
          part += cube.weight[k] * Eigen::Vector3d(p[0], p[1], p[2]);
        }
        if (!part.isZero()) split->add(static_cast<std::uint16_t>(c), kd_pi.cwiseProduct(part));
      }
    }
    const bool specular = ks.maxCoeff() > 0;
    if (!at.skip && !(specular && exact)) return;
    for (std::size_t i = 0; i < fine.size(); ++i) {
      const Eigen::Vector3d& d = fine.directions()[i];
      const bool in_skip = at.skipped(d), in_lobe = specular && exact && exact->contains(d);
      if (!in_skip && !in_lobe) continue;
      const double cos_theta = d.dot(n);
      if (cos_theta <= 0 || centre.fine_dim[i].isZero()) continue;
      const Eigen::Vector3d radiance = centre.fine_dim[i].cast<double>() * fine.solid_angles()[i];
      const Eigen::Vector3d value = in_skip ? (-cos_theta * kd_pi).cwiseProduct(radiance).eval()
                                            : (ks * model->specular_factor(n, v, d)).cwiseProduct(radiance).eval();
      at.add(split ? centre.fine_component[i] : std::uint16_t{0}, value);
    }
  } else if (!model) {
    for (std::size_t i = 0; i < fine.size(); ++i) {
      const Eigen::Vector3d& d = fine.directions()[i];
      if (d.dot(n) <= 0 || at.skipped(d) || centre.fine_dim[i].isZero()) continue;
      const Eigen::Vector3d value = weight(d).cwiseProduct(centre.fine_dim[i].cast<double>()) * fine.solid_angles()[i];
      at.add(split ? centre.fine_component[i] : std::uint16_t{0}, value);
    }
  }
}

// 3. The coarse dome at p: the parallax of the dim rest (L_dim(p) - L_dim(c)) where it
// is resolved, and what the objects block of it. A node whose surface, seen from the
// centre, shifts by less than the coarse dome's spacing between c and p keeps the
// centre's light (no field ray): traced at p, a checker edge shifted by less than a
// coarse cell only adds the coarse dome's aliasing to the sum.
template <class Weight>
void LightIntegrator::add_coarse_parallax(ImportancePoint& at, const Weight& weight, std::size_t* rays) const {
  const Centre& centre = at.centre;
  const Eigen::Vector3d& origin = at.origin;
  const double shift = (origin - objects_.bounds(at.object).centre).norm();
  const double min_parallax = dome_.mean_spacing_rad();
  thread_local std::vector<std::uint32_t> nodes;
  thread_local std::vector<std::uint32_t> kept;  // the centre's light, shadow rays only
  thread_local std::vector<Ray> shadow_rays;
  thread_local std::vector<float> shadow_far;
  thread_local std::vector<std::uint8_t> occluded;
  nodes.clear();
  kept.clear();
  for (std::size_t i = 0; i < dome_.size(); ++i) {
    const Eigen::Vector3d& d = dome_.directions()[i];
    if (d.dot(at.n) <= 0 || at.skipped(d)) continue;
    if (shift < min_parallax * centre.coarse_distance[i]) {
      if (at.shadows && at.in_cones(d)) kept.push_back(static_cast<std::uint32_t>(i));
      continue;
    }
    nodes.push_back(static_cast<std::uint32_t>(i));
  }
  if (!kept.empty()) {
    shadow_rays.clear();
    shadow_far.clear();
    for (std::uint32_t node : kept) {
      shadow_rays.push_back(Ray{origin, dome_.directions()[node]});
      shadow_far.push_back(static_cast<float>(centre.coarse_distance[node] + shift));
    }
    occluded.resize(kept.size());
    objects_.occluded(shadow_rays, 0.0, shadow_far, occluded);
    if (rays) *rays += kept.size();
    for (std::size_t i = 0; i < kept.size(); ++i) {
      if (!occluded[i]) continue;
      const Eigen::Vector3d& d = dome_.directions()[kept[i]];
      const Eigen::Vector3d value =
          weight(d).cwiseProduct(centre.coarse_dim[kept[i]].cast<double>()) * dome_.solid_angles()[kept[i]];
      at.add(at.split ? centre.node_component[kept[i]] : std::uint16_t{0}, -value);
    }
  }
  if (nodes.empty()) return;
  thread_local std::vector<Ray> node_rays;
  thread_local std::vector<FieldHit> node_hits;
  thread_local std::vector<Eigen::Vector3f> node_radiance;
  node_rays.resize(nodes.size());
  node_hits.resize(nodes.size());
  node_radiance.resize(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) node_rays[i] = Ray{origin, dome_.directions()[nodes[i]]};
  field_.trace(node_rays, node_hits, node_radiance);
  if (rays) *rays += nodes.size();
  // Shadow rays for the nodes inside the objects' cones.
  occluded.assign(nodes.size(), 0);
  if (at.shadows) {
    shadow_rays.clear();
    shadow_far.clear();
    thread_local std::vector<std::size_t> which;
    which.clear();
    for (std::size_t i = 0; i < nodes.size(); ++i) {
      if (!at.in_cones(node_rays[i].direction)) continue;
      shadow_rays.push_back(node_rays[i]);
      shadow_far.push_back(node_hits[i].distance);
      which.push_back(i);
    }
    thread_local std::vector<std::uint8_t> hit;
    hit.resize(shadow_rays.size());
    if (!shadow_rays.empty()) objects_.occluded(shadow_rays, 0.0, shadow_far, hit);
    if (rays) *rays += shadow_rays.size();
    for (std::size_t j = 0; j < which.size(); ++j) occluded[which[j]] = hit[j];
  }
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const std::uint32_t node = nodes[i];
    const Eigen::Vector3d& d = dome_.directions()[node];
    const Eigen::Vector3d dim_p = node_radiance[i].maxCoeff() > centre.bright_threshold
                                      ? Eigen::Vector3d::Zero().eval()
                                      : node_radiance[i].cast<double>().eval();
    const Eigen::Vector3d seen = occluded[i] ? Eigen::Vector3d::Zero().eval() : dim_p;
    const Eigen::Vector3d w = weight(d) * dome_.solid_angles()[node];
    if (at.split) {
      at.add(basis_->of_hit(node_hits[i]), w.cwiseProduct(seen));
      at.add(centre.node_component[node], -w.cwiseProduct(centre.coarse_dim[node].cast<double>()));
    } else {
      at.sum += w.cwiseProduct(seen - centre.coarse_dim[node].cast<double>());
    }
  }
}

template <class Weight>
Eigen::Vector3d LightIntegrator::importance_sum(std::size_t object, const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                                bool shadowed, const Weight& weight, const std::optional<Cone>& skip,
                                                const std::optional<Cone>& exact, std::size_t* rays,
                                                LightSplit* split, const TorranceSparrow* model,
                                                const Eigen::Vector3d& v) const {
  const Eigen::Vector3d origin = p + kRayOffsetM * n;
  const bool shadows = shadowed && !objects_.empty();
  ImportancePoint at{centre_[object],
                     object,
                     origin,
                     n,
                     shadows,
                     shadows ? object_cones(origin, dome_.mean_spacing_rad(), object) : std::vector<Cone>{},
                     shadows ? object_cones(origin, 0.0, object) : std::vector<Cone>{},
                     skip,
                     split};
  add_bright_patches(at, weight, exact, rays);
  add_dim_rest(at, weight, exact, model, v);
  add_coarse_parallax(at, weight, rays);
  return at.sum;
}

void LightIntegrator::distant_view(std::size_t object, const Eigen::Vector3d& origin,
                                   const std::vector<std::uint32_t>& nodes, std::vector<Eigen::Vector3f>& radiance,
                                   std::vector<std::uint8_t>& blocked, std::vector<std::uint16_t>* components,
                                   bool shadowed, std::size_t* rays) const {
  thread_local std::vector<Ray> ray_buffer;
  thread_local std::vector<float> t_far;
  radiance.resize(nodes.size());
  blocked.assign(nodes.size(), 0);
  if (components) components->resize(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    radiance[i] = centre_[object].radiance[nodes[i]];
    if (components) (*components)[i] = centre_[object].node_component[nodes[i]];
  }
  if (!shadowed || objects_.empty()) return;
  ray_buffer.resize(nodes.size());
  t_far.assign(nodes.size(), std::numeric_limits<float>::infinity());
  for (std::size_t i = 0; i < nodes.size(); ++i) ray_buffer[i] = Ray{origin, dome_.directions()[nodes[i]]};
  objects_.occluded(ray_buffer, 0.0, t_far, blocked);
  if (rays) *rays += nodes.size();
}

template <class Weight>
Eigen::Vector3d LightIntegrator::sum_nodes(const GeodesicDome& dome, const std::vector<std::uint32_t>& nodes,
                                           const std::vector<Eigen::Vector3f>& radiance,
                                           const std::vector<std::uint8_t>& blocked, const Weight& weight,
                                           const std::vector<std::uint16_t>* components, LightSplit* split) {
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    if (blocked[i]) continue;
    const Eigen::Vector3d& l = dome.directions()[nodes[i]];
    const Eigen::Vector3d value = weight(l).cwiseProduct(radiance[i].cast<double>()) * dome.solid_angles()[nodes[i]];
    out += value;
    if (split) split->add((*components)[i], value);
  }
  return out;
}

// One irradiance method for one object (render_options.h), each its own type behind
// this interface, as pbrt's lights are: the integrator holds one per object and the
// renderer asks it, never the method's name.
class LightIntegrator::Method {
 public:
  Method(const LightIntegrator& integrator, std::size_t object) : li_(integrator), object_(object) {}
  virtual ~Method() = default;
  // Eq. 14 at p (on or near the object) with unit normal n.
  virtual Eigen::Vector3d irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, bool shadowed,
                                     std::size_t* rays) const = 0;
  // Eq. 15 at a point of the object's surface seen from v, with the object's shadows.
  virtual Eigen::Vector3d shade(const ObjectHit& hit, const Eigen::Vector3d& v, std::size_t* rays,
                                LightSplit* split) const = 0;

 protected:
  const LightIntegrator& li_;
  const std::size_t object_;
};

namespace {

// The per-channel Torrance-Sparrow weight of light from l, seen from v.
struct ModelWeight {
  const TorranceSparrow& model;
  const Eigen::Vector3d& n;
  const Eigen::Vector3d& v;
  Eigen::Vector3d operator()(const Eigen::Vector3d& l) const { return model.weight(n, v, l); }
};

}  // namespace

// The paper: the field and the shadows traced at the point, node by node.
class LightIntegrator::UniformDome final : public LightIntegrator::Method {
 public:
  using Method::Method;
  Eigen::Vector3d irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, bool shadowed,
                             std::size_t* rays) const override {
    return li_.irradiance(p, n, shadowed, rays);
  }
  Eigen::Vector3d shade(const ObjectHit& hit, const Eigen::Vector3d& v, std::size_t* rays,
                        LightSplit* split) const override {
    thread_local std::vector<Eigen::Vector3f> radiance;
    thread_local std::vector<std::uint8_t> blocked;
    thread_local std::vector<std::uint16_t> components;
    const Eigen::Vector3d& n = hit.normal;
    const std::vector<std::uint32_t> nodes = li_.dome_.hemisphere(n);
    li_.trace_nodes(li_.dome_, hit.point + kRayOffsetM * n, nodes, true, radiance, blocked, rays,
                    split ? &components : nullptr);
    return sum_nodes(li_.dome_, nodes, radiance, blocked, ModelWeight{li_.objects_.model(object_), n, v},
                     &components, split);
  }
};

// L(p, d) ≈ L(c, d): the centre's view, the point's own shadow rays.
class LightIntegrator::DistantEnvironment final : public LightIntegrator::Method {
 public:
  using Method::Method;
  Eigen::Vector3d irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, bool shadowed,
                             std::size_t* rays) const override {
    thread_local std::vector<Eigen::Vector3f> radiance;
    thread_local std::vector<std::uint8_t> blocked;
    const std::vector<std::uint32_t> nodes = li_.dome_.hemisphere(n);
    li_.distant_view(object_, p + kRayOffsetM * n, nodes, radiance, blocked, nullptr, shadowed, rays);
    return sum_nodes(li_.dome_, nodes, radiance, blocked, CosineWeight{n}, nullptr, nullptr);
  }
  Eigen::Vector3d shade(const ObjectHit& hit, const Eigen::Vector3d& v, std::size_t* rays,
                        LightSplit* split) const override {
    thread_local std::vector<Eigen::Vector3f> radiance;
    thread_local std::vector<std::uint8_t> blocked;
    thread_local std::vector<std::uint16_t> components;
    const Eigen::Vector3d& n = hit.normal;
    const std::vector<std::uint32_t> nodes = li_.dome_.hemisphere(n);
    li_.distant_view(object_, hit.point + kRayOffsetM * n, nodes, radiance, blocked, split ? &components : nullptr,
                     true, rays);
    return sum_nodes(li_.dome_, nodes, radiance, blocked, ModelWeight{li_.objects_.model(object_), n, v},
                     &components, split);
  }
};

// Matte objects: the irradiance of the centre's nine SH coefficients, no ray.
class LightIntegrator::Sh9Irradiance final : public LightIntegrator::Method {
 public:
  Sh9Irradiance(const LightIntegrator& integrator, std::size_t object) : Method(integrator, object) {
    const VirtualObject& o = li_.objects_.objects()[object];
    if (!is_matte(o.material)) {
      throw Error(ErrorCode::kInvalidArgument,
                  "LightIntegrator: SH9 shading is for matte objects (ks = 0), not '" + o.name + "'");
    }
  }
  Eigen::Vector3d irradiance(const Eigen::Vector3d&, const Eigen::Vector3d& n, bool, std::size_t*) const override {
    return li_.centre_[object_].sh9.irradiance(n).cwiseMax(0.0);
  }
  Eigen::Vector3d shade(const ObjectHit& hit, const Eigen::Vector3d&, std::size_t*, LightSplit* split) const override {
    const Material& m = li_.objects_.model(hit.object).material();
    const Eigen::Vector3d kd(m.kd[0], m.kd[1], m.kd[2]);
    const Eigen::Vector3d& n = hit.normal;
    const Eigen::Vector3d unclamped = kd.cwiseProduct(li_.centre_[object_].sh9.irradiance(n)) / std::numbers::pi;
    if (split) {
      // The clamp at zero is not linear: a channel it clamps has no part.
      const auto& parts = li_.centre_[object_].sh9_parts;
      for (std::size_t k = 0; k < parts.size(); ++k) {
        Eigen::Vector3d part = kd.cwiseProduct(parts[k].irradiance(n)) / std::numbers::pi;
        for (int c = 0; c < 3; ++c) {
          if (!(unclamped[c] > 0)) part[c] = 0;
        }
        split->add(static_cast<std::uint16_t>(k), part);
      }
    }
    return unclamped.cwiseMax(0.0);
  }
};

// The light split by brightness (light_integrator.h): bright patches as area lights,
// the dim rest from the centre with the parallax corrected, the specular lobe traced.
class LightIntegrator::Importance final : public LightIntegrator::Method {
 public:
  using Method::Method;
  Eigen::Vector3d irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, bool shadowed,
                             std::size_t* rays) const override {
    return li_.importance_sum(object_, p, n, shadowed, CosineWeight{n}, std::nullopt, std::nullopt, rays);
  }
  Eigen::Vector3d shade(const ObjectHit& hit, const Eigen::Vector3d& v, std::size_t* rays,
                        LightSplit* split) const override {
    const TorranceSparrow& model = li_.objects_.model(hit.object);
    const Eigen::Vector3d& n = hit.normal;
    const ModelWeight weight{model, n, v};
    Eigen::Vector3d out = Eigen::Vector3d::Zero();
    std::optional<Cone> lobe;
    const double radius = model.lobe_radius_rad(kLobeFraction);
    if (!is_matte(model.material()) && radius <= kMaxTracedLobeRad && n.dot(v) > 0) {
      lobe = Cone{2 * n.dot(v) * n - v, std::cos(radius)};
      out += lobe_dim_light(hit, *lobe, weight, rays, split);
    }
    std::optional<Cone> exact;
    if (!is_matte(model.material()) && n.dot(v) > 0) {
      const double reach = model.lobe_radius_rad(kPooledLobeFraction);
      exact = Cone{2 * n.dot(v) * n - v, reach < std::numbers::pi ? std::cos(reach) : -1.0};
    }
    return out + li_.importance_sum(object_, hit.point, n, true, weight, lobe, exact, rays, split, &model, v);
  }

 private:
  // The dim light in the specular lobe about the mirror direction, traced at the point
  // on the fine dome. A lamp in the lobe is its bright patches' (step 1 of
  // importance_sum): a strip 0.011 rad wide between nodes 0.035 rad apart would light
  // the highlight by whichever nodes land on it.
  Eigen::Vector3d lobe_dim_light(const ObjectHit& hit, const Cone& lobe, const ModelWeight& weight,
                                 std::size_t* rays, LightSplit* split) const {
    thread_local std::vector<Eigen::Vector3f> radiance;
    thread_local std::vector<std::uint8_t> blocked;
    thread_local std::vector<std::uint16_t> components;
    thread_local std::vector<std::uint32_t> lobe_nodes;
    const Eigen::Vector3d& n = hit.normal;
    const GeodesicDome& fine = *li_.lobe_dome_;
    lobe_nodes.clear();
    for (std::size_t i = 0; i < fine.size(); ++i) {
      const Eigen::Vector3d& d = fine.directions()[i];
      if (d.dot(n) > 0 && lobe.contains(d)) lobe_nodes.push_back(static_cast<std::uint32_t>(i));
    }
    li_.trace_nodes(fine, hit.point + kRayOffsetM * n, lobe_nodes, true, radiance, blocked, rays,
                    split ? &components : nullptr);
    const float bright = li_.centre_[object_].bright_threshold;
    for (std::size_t i = 0; i < lobe_nodes.size(); ++i) {
      if (radiance[i].maxCoeff() > bright) blocked[i] = 1;  // the bright patches' part
    }
    return sum_nodes(fine, lobe_nodes, radiance, blocked, weight, &components, split);
  }
};

std::unique_ptr<const LightIntegrator::Method> LightIntegrator::make_method(IrradianceMethod method,
                                                                            std::size_t object) const {
  switch (method) {
    case IrradianceMethod::kUniformDome: return std::make_unique<UniformDome>(*this, object);
    case IrradianceMethod::kImportance: return std::make_unique<Importance>(*this, object);
    case IrradianceMethod::kDistantEnvironment: return std::make_unique<DistantEnvironment>(*this, object);
    case IrradianceMethod::kSh9: return std::make_unique<Sh9Irradiance>(*this, object);
  }
  throw Error(ErrorCode::kInvalidArgument, "LightIntegrator: unknown irradiance method");
}

// Here, where Method is complete.
LightIntegrator::~LightIntegrator() = default;

Eigen::Vector3d LightIntegrator::irradiance_by_method(std::size_t object, const Eigen::Vector3d& p,
                                                      const Eigen::Vector3d& n, bool shadowed,
                                                      std::size_t* rays) const {
  return per_object_[object]->irradiance(p, n, shadowed, rays);
}

Eigen::Vector3d LightIntegrator::table_importance(const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                                  bool blocked_only, std::size_t* rays, LightSplit* split) const {
  const Centre& centre = centre_[*table_object_];
  const Eigen::Vector3d origin = p + kRayOffsetM * n;
  const std::vector<Cone> cones = object_cones(origin, dome_.mean_spacing_rad());
  auto in_cones = [&](const Eigen::Vector3d& d) {
    return std::any_of(cones.begin(), cones.end(), [&](const Cone& c) { return c.contains(d); });
  };
  // A patch is one direction: its cone needs no dome cell's margin.
  const std::vector<Cone> patch_cones = object_cones(origin, 0.0);
  auto in_patch_cones = [&](const Eigen::Vector3d& d) {
    return std::any_of(patch_cones.begin(), patch_cones.end(), [&](const Cone& c) { return c.contains(d); });
  };
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  auto add = [&](std::uint16_t component, const Eigen::Vector3d& value) {
    sum += value;
    if (split) split->add(component, value);
  };
  thread_local std::vector<Ray> shadow_rays;
  thread_local std::vector<float> shadow_far;
  thread_local std::vector<Eigen::Vector3d> shadow_value;
  thread_local std::vector<std::uint16_t> shadow_component;
  thread_local std::vector<std::uint8_t> occluded;
  shadow_rays.clear();
  shadow_far.clear();
  shadow_value.clear();
  shadow_component.clear();
  // 1. The bright patches, one shadow ray each where an object may block them; for the
  // blocked part only those of the cull cells an object's cone may meet.
  auto cell_may_be_blocked = [&](const Centre::CullCell& c) {
    Eigen::Vector3d u = c.centre;
    double sin_a = c.radius;
    if (!c.distant) {
      u = c.centre - origin;
      const double d = u.norm();
      if (!(d > c.radius)) return true;
      u /= d;
      sin_a = c.radius / d;
    }
    if (sin_a >= 1) return true;
    const double cos_a = std::sqrt(1 - sin_a * sin_a);
    return std::any_of(patch_cones.begin(), patch_cones.end(),
                       [&](const Cone& cone) { return cone.meets(u, sin_a, cos_a); });
  };
  if (!blocked_only) {
    // E1: every cluster pooled where the cosine is smooth over it (not across the
    // horizon), unshadowed.
    for (const Centre::PooledCluster& cluster : centre.pooled) {
      const bool one_by_one =
          cluster.sin_reach >= kMaxPooledReach || std::abs(cluster.pooled.direction.dot(n)) <= cluster.sin_reach;
      auto take = [&](const BrightPatch& b) {
        Eigen::Vector3d l;
        double omega, distance;
        if (!b.seen_from(origin, l, omega, distance)) return;
        const double cos_theta = l.dot(n);
        if (cos_theta > 0) add(b.component, b.radiance * (cos_theta * omega));
      };
      if (one_by_one) {
        for (std::uint32_t k = cluster.begin; k < cluster.end; ++k) take(centre.bright[centre.by_cluster[k]]);
      } else {
        take(cluster.pooled);
      }
    }
  }
  for (const Centre::CullCell& cell : centre.cull_cells) {
    if (!blocked_only) break;
    if (objects_.empty() || !cell_may_be_blocked(cell)) continue;
    for (std::uint32_t i = cell.begin; i < cell.end; ++i) {
      const BrightPatch& b = centre.bright[i];
      Eigen::Vector3d l;
      double omega, distance;
      if (!b.seen_from(origin, l, omega, distance)) continue;
      const double cos_theta = l.dot(n);
      if (cos_theta <= 0) continue;
      const Eigen::Vector3d value = b.radiance * (cos_theta * omega);
      if (!blocked_only) {
        add(b.component, value);  // E1: unshadowed
      } else if (in_patch_cones(l)) {
        shadow_rays.push_back(Ray{origin, l});
        shadow_far.push_back(static_cast<float>(distance));
        shadow_value.push_back(value);
        shadow_component.push_back(b.component);
      }
    }
  }
  if (!shadow_rays.empty()) {
    occluded.resize(shadow_rays.size());
    objects_.occluded(shadow_rays, 0.0, shadow_far, occluded);
    if (rays) *rays += shadow_rays.size();
    for (std::size_t i = 0; i < shadow_rays.size(); ++i) {
      if (occluded[i]) add(shadow_component[i], shadow_value[i]);
    }
  }
  // 2. The dim rest on the dome at p (the bright part of it is the patches').
  thread_local std::vector<std::uint32_t> nodes;
  nodes.clear();
  for (std::size_t i = 0; i < dome_.size(); ++i) {
    const Eigen::Vector3d& d = dome_.directions()[i];
    if (d.dot(n) <= 0) continue;
    if (blocked_only && (objects_.empty() || !in_cones(d))) continue;
    nodes.push_back(static_cast<std::uint32_t>(i));
  }
  if (nodes.empty()) return sum;
  thread_local std::vector<Eigen::Vector3f> radiance;
  thread_local std::vector<std::uint8_t> blocked;
  thread_local std::vector<std::uint16_t> components;
  trace_nodes(dome_, origin, nodes, blocked_only, radiance, blocked, rays, split ? &components : nullptr);
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    if (blocked_only && !blocked[i]) continue;
    if (radiance[i].maxCoeff() > centre.bright_threshold) continue;
    const Eigen::Vector3d& d = dome_.directions()[nodes[i]];
    add(split ? components[i] : std::uint16_t{0}, radiance[i].cast<double>() * (d.dot(n) * dome_.solid_angles()[nodes[i]]));
  }
  return sum;
}

Eigen::Vector3d LightIntegrator::blocked_irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                                    std::size_t* rays, LightSplit* split) const {
  if (objects_.empty()) return Eigen::Vector3d::Zero();
  if (table_object_) return table_importance(p, n, true, rays, split);
  // Nodes within an object's bounding cone (widened by the spacing of the dome so no
  // node whose cell reaches the object is missed).
  const Eigen::Vector3d origin = p + kRayOffsetM * n;
  const std::vector<Cone> cones = object_cones(origin, dome_.mean_spacing_rad());
  thread_local std::vector<std::uint32_t> nodes;
  nodes.clear();
  for (std::size_t i = 0; i < dome_.size(); ++i) {
    const Eigen::Vector3d& dir = dome_.directions()[i];
    if (dir.dot(n) <= 0) continue;
    if (std::any_of(cones.begin(), cones.end(), [&](const Cone& c) { return c.contains(dir); })) {
      nodes.push_back(static_cast<std::uint32_t>(i));
    }
  }
  if (nodes.empty()) return Eigen::Vector3d::Zero();
  // The objects first, to any distance: most of the table sees no object along any
  // node, and only the nodes an object blocks need the map's radiance. Those are then
  // tested again up to the map's surface (an object behind the map hides nothing).
  thread_local std::vector<Ray> node_rays;
  thread_local std::vector<float> t_far;
  thread_local std::vector<std::uint8_t> blocked;
  node_rays.resize(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) node_rays[i] = Ray{origin, dome_.directions()[nodes[i]]};
  t_far.assign(nodes.size(), std::numeric_limits<float>::infinity());
  blocked.resize(nodes.size());
  objects_.occluded(node_rays, 0.0, t_far, blocked);
  if (rays) *rays += nodes.size();
  thread_local std::vector<std::uint32_t> blocked_nodes;
  thread_local std::vector<Eigen::Vector3f> radiance;
  thread_local std::vector<std::uint8_t> still_blocked;
  thread_local std::vector<std::uint16_t> components;
  blocked_nodes.clear();
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    if (blocked[i]) blocked_nodes.push_back(nodes[i]);
  }
  if (blocked_nodes.empty()) return Eigen::Vector3d::Zero();
  trace_nodes(dome_, origin, blocked_nodes, true, radiance, still_blocked, rays, split ? &components : nullptr);
  Eigen::Vector3d e = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < blocked_nodes.size(); ++i) {
    if (!still_blocked[i]) continue;
    const std::uint32_t node = blocked_nodes[i];
    const Eigen::Vector3d value =
        radiance[i].cast<double>() * (dome_.directions()[node].dot(n) * dome_.solid_angles()[node]);
    e += value;
    if (split) split->add(components[i], value);
  }
  return e;
}

Eigen::Vector3d LightIntegrator::table_irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                                  std::size_t* rays, LightSplit* split) const {
  if (table_object_) return table_importance(p, n, false, rays, split);
  return irradiance(p, n, false, rays, split);
}

Eigen::Vector3d LightIntegrator::shade(const ObjectHit& hit, const Eigen::Vector3d& v, std::size_t* rays,
                                       LightSplit* split) const {
  return per_object_[hit.object]->shade(hit, v, rays, split);
}

double LightIntegrator::distant_environment_error(std::size_t object) const {
  const BoundingSphere& s = objects_.bounds(object);
  double worst = 0;
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign : {-1, 1}) {
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n[axis] = sign;
      const Eigen::Vector3d p = s.centre + s.radius * n;
      const Eigen::Vector3d near = irradiance(p, n, false);
      Eigen::Vector3d far = Eigen::Vector3d::Zero();
      for (std::size_t i = 0; i < dome_.size(); ++i) {
        const double c = dome_.directions()[i].dot(n);
        if (c > 0) far += centre_radiance(object)[i].cast<double>() * (c * dome_.solid_angles()[i]);
      }
      const double scale = near.maxCoeff();
      if (scale > 0) worst = std::max(worst, (far - near).cwiseAbs().maxCoeff() / scale);
    }
  }
  return worst;
}

}  // namespace omnilux
