#include "sim/truth_lighting.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "render/light_integrator.h"

namespace omnilux {
namespace {

// A shadow ray towards an emitter sample stops this fraction short of it, so that the
// emitter's own triangles do not occlude it (float hits at metres are good to ~1e-6).
constexpr double kShadowRayShortening = 1e-5;

// The cone of a bounding sphere seen from `origin`; every direction when inside it.
struct Cone {
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  double cos_half = -1;
  bool contains(const Eigen::Vector3d& d) const { return d.dot(axis) >= cos_half; }
};

}  // namespace

TruthLighting::TruthLighting(const SimScene& scene, const ObjectScene& objects, const TruthOptions& options)
    : scene_(scene),
      objects_(objects),
      reflected_(scene, SimRadianceField::Light::kReflected),
      dome_(std::max(1, options.reflected_frequency)) {
  if (!(options.emitter_spacing_m > 0) || options.max_strata_per_side < 1 || options.reflected_frequency < 1) {
    throw Error(ErrorCode::kInvalidArgument,
                "TruthLighting: emitter_spacing_m must be > 0, max_strata_per_side and reflected_frequency >= 1");
  }
  static const std::vector<Eigen::Vector4d> kWhole = {Eigen::Vector4d(0, 0, 1, 1)};
  for (const Panel& panel : scene.panels()) {
    if (!panel.emits()) continue;
    for (const Eigen::Vector4d& rect : panel.emitting_rects.empty() ? kWhole : panel.emitting_rects) {
      const double du = rect[2] - rect[0], dv = rect[3] - rect[1];
      auto strata = [&](double length_m) {
        return std::clamp(static_cast<int>(std::ceil(length_m / options.emitter_spacing_m)), 1,
                          options.max_strata_per_side);
      };
      const int nu = strata(panel.edge_u.norm() * du), nv = strata(panel.edge_v.norm() * dv);
      const double area = panel.area() * du * dv / (nu * nv);
      for (int a = 0; a < nu; ++a) {
        for (int b = 0; b < nv; ++b) {
          const double u = rect[0] + du * (a + 0.5) / nu, v = rect[1] + dv * (b + 0.5) / nv;
          const Eigen::Vector3d radiance = panel.emitted(u, v).cast<double>();
          if (radiance.maxCoeff() <= 0) continue;
          samples_.push_back({panel.point(u, v), panel.normal(), radiance, area});
        }
      }
    }
  }
}

template <class Weight>
Eigen::Vector3d TruthLighting::gather(const Eigen::Vector3d& p, const Eigen::Vector3d& n, Mode mode,
                                      const Weight& weight, std::size_t* rays) const {
  const Eigen::Vector3d origin = p + kRayOffsetM * n;
  std::vector<Cone> cones;
  if (mode != Mode::kUnshadowed) {
    for (std::size_t k = 0; k < objects_.objects().size(); ++k) {
      const BoundingSphere& s = objects_.bounds(k);
      const Eigen::Vector3d to = s.centre - origin;
      const double d = to.norm();
      Cone c;
      if (d > s.radius) {
        c.axis = to / d;
        c.cos_half = std::sqrt(1 - (s.radius / d) * (s.radius / d));
      }
      cones.push_back(c);
    }
  }
  auto in_cones = [&](const Eigen::Vector3d& w) {
    return std::any_of(cones.begin(), cones.end(), [&](const Cone& c) { return c.contains(w); });
  };

  // Every light sample: its ray, where it ends, its weighted contribution and whether
  // a virtual object may block it.
  struct LightSample {
    Ray ray;
    float t_far = 0;
    Eigen::Vector3d contribution;
    bool may_block = false;
    bool blocked = false;
  };
  thread_local std::vector<LightSample> samples;
  samples.clear();
  std::size_t traced = 0;

  // The emitters by their area, with shadow rays against the scene: what the scene
  // itself hides contributes nothing either way.
  thread_local std::vector<TraceRay> shadow;
  thread_local std::vector<std::uint8_t> hidden;
  shadow.clear();
  for (const EmitterSample& s : samples_) {
    const Eigen::Vector3d d = s.point - origin;
    const double dist2 = d.squaredNorm();
    if (!(dist2 > 0)) continue;
    const double dist = std::sqrt(dist2);
    const Eigen::Vector3d w = d / dist;
    const double cos_p = n.dot(w), cos_e = -s.normal.dot(w);
    if (cos_p <= 0 || cos_e <= 0) continue;
    const bool cone = mode != Mode::kUnshadowed && in_cones(w);
    if (mode == Mode::kBlockedOnly && !cone) continue;
    LightSample& l = samples.emplace_back();
    l.ray = Ray{origin, w};
    l.t_far = static_cast<float>(dist * (1 - kShadowRayShortening));
    l.contribution = weight(w).cwiseProduct(s.radiance) * (cos_e * s.area / dist2);
    l.may_block = cone;
    shadow.push_back(TraceRay::from(l.ray, 0.0, l.t_far));
  }
  hidden.resize(shadow.size());
  scene_.geometry().occluded(shadow, hidden);
  traced += shadow.size();
  std::size_t kept = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (!hidden[i]) samples[kept++] = samples[i];
  }
  samples.resize(kept);

  // The reflected light on the dome.
  thread_local std::vector<Ray> node_rays;
  thread_local std::vector<std::uint32_t> used;
  thread_local std::vector<FieldHit> hits;
  thread_local std::vector<Eigen::Vector3f> radiance;
  node_rays.clear();
  used.clear();
  for (std::uint32_t i : dome_.hemisphere(n)) {
    const Eigen::Vector3d& d = dome_.directions()[i];
    if (mode == Mode::kBlockedOnly && !in_cones(d)) continue;
    node_rays.push_back(Ray{origin, d});
    used.push_back(i);
  }
  hits.resize(node_rays.size());
  radiance.resize(node_rays.size());
  reflected_.trace(node_rays, hits, radiance);
  traced += node_rays.size();
  for (std::size_t j = 0; j < used.size(); ++j) {
    const Eigen::Vector3d& d = dome_.directions()[used[j]];
    LightSample& l = samples.emplace_back();
    l.ray = node_rays[j];
    l.t_far = hits[j].distance;
    l.contribution = weight(d).cwiseProduct(radiance[j].cast<double>()) * dome_.solid_angles()[used[j]];
    l.may_block = mode != Mode::kUnshadowed && in_cones(d);
  }

  // The virtual objects' shadows, traced only inside their cones.
  if (mode != Mode::kUnshadowed) {
    thread_local std::vector<Ray> object_rays;
    thread_local std::vector<float> object_far;
    thread_local std::vector<std::uint8_t> blocked;
    object_rays.clear();
    object_far.clear();
    for (const LightSample& l : samples) {
      if (!l.may_block) continue;
      object_rays.push_back(l.ray);
      object_far.push_back(l.t_far);
    }
    blocked.assign(object_rays.size(), 0);
    if (!object_rays.empty()) objects_.occluded(object_rays, 0.0, object_far, blocked);
    traced += object_rays.size();
    std::size_t j = 0;
    for (LightSample& l : samples) {
      if (l.may_block) l.blocked = blocked[j++] != 0;
    }
  }

  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const LightSample& l : samples) {
    const bool count = mode == Mode::kUnshadowed || (mode == Mode::kShadowed ? !l.blocked : l.blocked);
    if (count) sum += l.contribution;
  }
  if (rays) *rays += traced;
  return sum;
}

Eigen::Vector3d TruthLighting::irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, bool shadowed,
                                          std::size_t* rays) const {
  const Eigen::Vector3d unit = n.normalized();
  auto cosine = [&](const Eigen::Vector3d& l) -> Eigen::Vector3d { return Eigen::Vector3d::Constant(unit.dot(l)); };
  return gather(p, unit, shadowed ? Mode::kShadowed : Mode::kUnshadowed, cosine, rays);
}

Eigen::Vector3d TruthLighting::table_irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                                std::size_t* rays, LightSplit* /*split: no basis*/) const {
  return irradiance(p, n, false, rays);
}

Eigen::Vector3d TruthLighting::blocked_irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                                  std::size_t* rays, LightSplit* /*split: no basis*/) const {
  const Eigen::Vector3d unit = n.normalized();
  auto cosine = [&](const Eigen::Vector3d& l) -> Eigen::Vector3d { return Eigen::Vector3d::Constant(unit.dot(l)); };
  return gather(p, unit, Mode::kBlockedOnly, cosine, rays);
}

Eigen::Vector3d TruthLighting::shade(const ObjectHit& hit, const Eigen::Vector3d& v, std::size_t* rays,
                                     LightSplit* /*split: no basis*/) const {
  const TorranceSparrow& model = objects_.model(hit.object);
  auto brdf = [&](const Eigen::Vector3d& l) -> Eigen::Vector3d { return model.weight(hit.normal, v, l); };
  return gather(hit.point, hit.normal, Mode::kShadowed, brdf, rays);
}

std::array<float, 3> sim_viewport_scale(const SceneOptions& scene, double exposure_us) {
  const ViewportSimOptions& v = scene.viewport;
  const float s = static_cast<float>(exposure_us * 1e-6 * v.gain * v.sensor.sensitivity);
  return {s, s, s};
}

TruthRender render_truth_layers(const SimScene& scene, const TsaiCamera& viewport, std::vector<VirtualObject> objects,
                                const RenderOptions& options, const TruthOptions& truth,
                                const std::optional<cv::Rect>& region) {
  if (const Problems problems = options.validate(); !problems.empty()) {
    throw Error(ErrorCode::kInvalidArgument, "render_truth_layers: render." + problems.front().field + ": " +
                                                 problems.front().message);
  }
  const ObjectScene object_scene(std::move(objects));
  const TruthLighting lighting(scene, object_scene, truth);
  TruthRender out;
  // The truth shades every pixel: it is what the lattice's means are measured against.
  RenderOptions every_pixel = options;
  every_pixel.lattice = false;
  out.layers = render_layers(lighting, object_scene, viewport, every_pixel, &out.stats, region);
  out.layers.photometric_scale = sim_viewport_scale(
      scene.options(), truth.viewport_exposure_us > 0 ? truth.viewport_exposure_us : scene.options().viewport.exposure_us);
  return out;
}

}  // namespace omnilux
