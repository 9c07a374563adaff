// The sums of the paper's Section IV over the nodes of a geodesic dome:
//
//   irradiance (Eq. 14)   E(p, n)   = Σ_i L(p, d_i) · S_i · cos θi · ω_i
//   shading    (Eq. 15)   L_r(p, v) = Σ_i f(n, v, d_i) · L(p, d_i) · S_i · ω_i
//
// over the dome nodes d_i above the surface (d_i · n > 0), where L(p, d) is what the
// radiance field sends to p from direction d (near field: it depends on p) and S_i
// is 1 unless a virtual object blocks the node.
//
// Methods, per object:
//   kUniformDome         the paper: one field ray and one shadow ray per node, at p
//   kImportance          the light split in two by brightness, as seen from the object's
//                        centre c:
//                        - bright surface patches (lamps, windows: radiance above
//                          kBrightFactor times the mean) — the field's own where it
//                          has them (the map: FEV1's pixels, which carry a thin lamp's
//                          flux exactly), else found on a ν = 64 dome — become
//                          small area lights at their 3D position, reprojected to p
//                          exactly (direction, solid angle by distance and patch
//                          orientation): no field ray; shadow rays only where an object
//                          may block them, one per cluster of patches (ν = 32 cells);
//                        - the dim rest is a ν = 32 sum from c (no ray) corrected for
//                          the parallax by the coarse dome at p (a control variate:
//                          + Σ_coarse (L_dim(p, d) - L_dim(c, d)) cos θ ω) on the nodes
//                          whose surface moves by more than the coarse spacing between
//                          c and p; the others only trace shadow rays where an object
//                          may block them;
//                        - for shiny materials, the dim light in the specular lobe
//                          about the mirror direction is traced at p on a ν = 32 dome
//                          (the bright patches in it stay area lights).
//                        A convex object casts no shadow on its own surface: points on it
//                        trace shadow rays only towards the other objects.
//                        What is smooth is summed once: a cluster of bright patches is one
//                        pooled patch off the specular lobe, and the dim rest's diffuse part
//                        comes from its irradiance tabulated over normals (only its lobe is
//                        summed node by node); the table's shadow rays go only to the
//                        patches of cells an object's cone meets.
//   kDistantEnvironment  L(p, d) ≈ L(c, d): the field is traced once per node from c;
//                        per point only shadow rays. Its error grows with the parallax,
//                        the object's size against its distance to the map
//                        (distant_environment_error estimates it).
//   kSh9                 for matte objects: the irradiance of the nine SH coefficients
//                        of L(c, ·) (Ramamoorthi & Hanrahan), no ray per point and no
//                        self-shadowing (exact only for convex objects).
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "render/geodesic_dome.h"
#include "render/layer_lighting.h"
#include "render/object_scene.h"
#include "render/radiance_field.h"
#include "render/render_options.h"
#include "render/spherical_harmonics.h"

namespace omnilux {

// Rays start this far off the surface along its normal (metres): well above float
// round-off at room scale (1e-7 m at 3 m), well below any feature of an object.
inline constexpr double kRayOffsetM = 1e-4;
// kImportance: the dome the bright patches are found on (40962 nodes, 0.017 rad
// apart, as fine as the converged reference), the dome of the dim rest seen from the
// centre (no ray per point; ν = 32 is where a checker a room's size away stops gaining
// from a finer dome: docs/benchmarks.md, "Trials behind the code"), and the dome of the
// specular lobe and of the shadow clusters.
inline constexpr int kImportanceBrightFrequency = 64;
inline constexpr int kImportanceDimFrequency = 32;
inline constexpr int kImportanceLobeFrequency = 32;
// kImportance: the cells the table's bright patches are culled by, against the objects'
// cones (ν = 16: 2562 cells, 0.07 rad apart).
inline constexpr int kCullFrequency = 16;
// kImportance: a node is bright when its largest channel exceeds this many times the
// mean over the sphere: lamps are tens to thousands of times the walls.
inline constexpr double kBrightFactor = 4.0;
// kImportance: the specular lobe is traced out to where its weight falls to this
// fraction of its peak, when that cone is at most kMaxTracedLobeRad wide (a rough lobe
// is as smooth as the dim light, and the fine sum from the centre covers it).
inline constexpr double kLobeFraction = 1e-2;
inline constexpr double kMaxTracedLobeRad = 0.5;
// kImportance: a cluster of bright patches is taken as one pooled patch at an object
// point unless the point's weight may vary over it: within the specular lobe out to
// where the lobe falls to kPooledLobeFraction of its peak (below the diffuse weight of
// a shiny metal), across the point's horizon or an object's cone edge, or when the
// cluster reaches wider than kMaxPooledReach (sine of its angular radius).
inline constexpr double kPooledLobeFraction = 1e-4;
// kImportance: the cube map of normals the dim rest's irradiance is tabulated on, cells
// a face side (0.065 rad apart: the cosine-convolved light is smooth at that scale).
inline constexpr int kNormalCells = 24;
inline constexpr double kMaxPooledReach = 0.1;
// ... and only patches whose normals agree (cosine to the pooled normal at least this).
inline constexpr double kPooledNormalCos = 0.99;

// E(p, n) of a field with no objects by importance, at a few points where a dome would
// alias thin lamps (the photometric link's board): the field's bright patches
// reprojected to each point, plus the dim rest on the ν = kImportanceBrightFrequency
// dome there (40962 rays a point). The first point's view sets the threshold
// (kBrightFactor times its mean radiance) and the patches for all. For a field without
// measured patches the bright nodes of that dome stay in the sum.
std::vector<Eigen::Vector3d> importance_irradiance(const RadianceField& field, std::span<const Eigen::Vector3d> points,
                                                  const Eigen::Vector3d& n);

// kImportance's threshold seen from `origin`: kBrightFactor times the mean radiance
// over the ν = kImportanceBrightFrequency dome there (infinite for a black view).
float importance_threshold(const RadianceField& field, const Eigen::Vector3d& origin);

class LightIntegrator : public LayerLighting {
 public:
  // `field` and `objects` must outlive the integrator. The environment seen from each
  // object's centre (for the distant methods, importance and the error estimates) is
  // traced here, once per object. Throws omnilux::Error (kInvalidArgument) for kSh9 on
  // an object with a specular part, or a method count that is not the object count.
  // With a `basis` (which must outlive the integrator), the sums can be split over it.
  LightIntegrator(const RadianceField& field, const ObjectScene& objects, int dome_frequency,
                  std::vector<IrradianceMethod> methods, const LightBasis* basis = nullptr);
  ~LightIntegrator() override;

  const GeodesicDome& dome() const { return dome_; }
  IrradianceMethod method(std::size_t object) const { return methods_[object]; }

  // Eq. 14 at p with unit normal n, by the uniform dome, from the field traced at p;
  // with the objects' shadows when `shadowed`. Adds the rays it traced to *rays.
  Eigen::Vector3d irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, bool shadowed,
                             std::size_t* rays = nullptr, LightSplit* split = nullptr) const;
  // Eq. 14 at a point of (or near) object k by that object's method.
  Eigen::Vector3d irradiance_by_method(std::size_t object, const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                       bool shadowed, std::size_t* rays = nullptr) const;
  // The part of E1 the objects block: Σ over the nodes above n that an object occludes.
  // Only directions inside an object's bounding cone are traced. E2 = E1 - blocked.
  // When an object uses kImportance and the field gave its bright patches (the map's
  // FEV1 pixels), the table is lit by importance too: every bright patch with its own
  // shadow ray where an object may block it (a penumbra is made of them; one ray per
  // cluster, as the objects use, visibly steps it), the dim rest
  // on the uniform dome at p. Otherwise by the uniform dome.
  Eigen::Vector3d blocked_irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, std::size_t* rays = nullptr,
                                     LightSplit* split = nullptr) const override;
  // E1 for the shadow ratio, unshadowed, by the same sum as the blocked part (so that
  // the two agree): importance or the uniform dome, as blocked_irradiance says.
  Eigen::Vector3d table_irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, std::size_t* rays = nullptr,
                                   LightSplit* split = nullptr) const override;
  // Eq. 15 at an object's surface point seen from direction v (unit, towards the
  // viewer), by the object's method.
  Eigen::Vector3d shade(const ObjectHit& hit, const Eigen::Vector3d& v, std::size_t* rays = nullptr,
                        LightSplit* split = nullptr) const override;
  const LightBasis* basis() const override { return basis_; }

  // The relative error of kDistantEnvironment for an object: the largest relative
  // difference of its irradiance against the near-field sum at six points on its
  // bounding sphere (±x, ±y, ±z), normals pointing out. The parallax, measured where it
  // is largest.
  double distant_environment_error(std::size_t object) const;

  // The environment seen from an object's centre, per dome node (R, G, B), and its SH9.
  const std::vector<Eigen::Vector3f>& centre_radiance(std::size_t object) const { return centre_[object].radiance; }
  const Sh9& centre_sh9(std::size_t object) const { return centre_[object].sh9; }
  // kImportance: how many bright patches the object's centre sees.
  std::size_t bright_patch_count(std::size_t object) const { return centre_[object].bright.size(); }

 private:
  // The methods, one type each behind Method (light_integrator.cpp).
  class Method;
  class UniformDome;
  class Importance;
  class DistantEnvironment;
  class Sh9Irradiance;
  std::unique_ptr<const Method> make_method(IrradianceMethod method, std::size_t object) const;

  // `direction` is from the object's centre.
  struct BrightPatch : SurfacePatch {
    std::uint32_t cluster = 0;  // node of the lobe dome nearest its direction
    std::uint16_t component = 0;  // in the basis
    // Its shadow cluster: one per lobe-dome node and component (dense from 0), so that
    // the patches sharing a shadow ray share a component.
    std::uint32_t shadow_cluster = 0;
  };
  struct Centre {
    std::vector<Eigen::Vector3f> radiance;  // per dome node
    Sh9 sh9;
    // kImportance
    float bright_threshold = 0;
    std::vector<Eigen::Vector3f> fine_dim;    // per node of the dim dome; zero where bright
    // E of fine_dim by normal (Σ max(0, n·d) L ω) on a cube map of normals, kNormalCells²
    // a face and a border of one cell (so that bilinear lookups never leave a face):
    // kImportance's diffuse part of the dim rest. With a basis, per component too.
    std::vector<Eigen::Vector3f> dim_irradiance;
    std::vector<float> dim_irradiance_parts;  // cell × component × 3
    std::vector<Eigen::Vector3f> coarse_dim;  // per dome node; zero where bright
    std::vector<float> coarse_distance;       // per dome node, to the field's surface (inf: distant)
    std::vector<BrightPatch> bright;  // in runs of one cull cell
    std::uint32_t shadow_clusters = 0;
    bool measured_patches = false;  // the field's own (the map's FEV1 pixels)
    // The runs of `bright` by cull cell (a node of a ν = kCullFrequency dome about its
    // direction), each with a sphere (or, distant, a cone) holding its patches: the
    // table's shadow rays go only to the cells an object's cone may meet.
    struct CullCell {
      std::uint32_t begin = 0, end = 0;
      Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // of the sphere; distant: unit direction
      double radius = 0;                                 // metres; distant: sine of the cone's half-angle
      bool distant = false;
    };
    std::vector<CullCell> cull_cells;
    // Each shadow cluster's patches pooled into one (flux-weighted radiance, area-weighted
    // point and normal) with the range of its patches in `by_cluster`: an object point
    // takes a cluster as one area light where the weight is smooth over it (off the
    // specular lobe), its patches one by one in the lobe.
    struct PooledCluster {
      BrightPatch pooled;
      std::uint32_t begin = 0, end = 0;
      double sin_reach = 0;  // the cluster's angular radius seen from the centre (sine)
    };
    std::vector<PooledCluster> pooled;
    std::vector<std::uint32_t> by_cluster;  // indices into `bright`
    // With a basis: the component of each dome node's light (radiance), of each dim
    // dome node's (fine_dim), and the SH9 of each component.
    std::vector<std::uint16_t> node_component;
    std::vector<std::uint16_t> fine_component;
    std::vector<Sh9> sh9_parts;

    // kImportance's steps after the bright patches are found (see build_centre).
    void sort_into_cull_cells();
    void pool_clusters(const Eigen::Vector3d& c);
    void tabulate_dim_irradiance(const GeodesicDome& dim, std::size_t parts);
  };
  // The steps of building one object's Centre (build_centre), from its centre c.
  std::vector<FieldHit> view_on_dome(const Eigen::Vector3d& c, Centre& centre) const;
  void find_bright_patches(const Eigen::Vector3d& c, const GeodesicDome& fine, Centre& centre) const;
  void view_dim_rest(const Eigen::Vector3d& c, Centre& centre) const;
  void build_centre(std::size_t k, const std::optional<GeodesicDome>& bright_dome);
  struct Cone {
    Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
    double cos_half = -1;  // -1: every direction
    bool contains(const Eigen::Vector3d& d) const { return d.dot(axis) >= cos_half; }
    // Whether it may hold a direction within an angle of sine sin_a (cosine cos_a) of
    // unit u.
    bool meets(const Eigen::Vector3d& u, double sin_a, double cos_a) const {
      if (cos_half <= -1) return true;
      const double sin_half = std::sqrt(std::max(0.0, 1 - cos_half * cos_half));
      // cos(half + a); past π every direction is within.
      const double cos_sum = cos_half * cos_a - sin_half * sin_a;
      if (sin_half * cos_a + cos_half * sin_a < 0 && cos_sum < 0) return true;
      return u.dot(axis) >= cos_sum;
    }
    // Whether it holds every direction within that angle of u.
    bool contains_all(const Eigen::Vector3d& u, double sin_a, double cos_a) const {
      if (cos_half <= -1) return true;
      const double sin_half = std::sqrt(std::max(0.0, 1 - cos_half * cos_half));
      // The cap fits when a <= half: cos(half - a) then.
      if (sin_half * cos_a - cos_half * sin_a < 0) return false;
      return u.dot(axis) >= cos_half * cos_a + sin_half * sin_a;
    }
  };

  // Near-field radiance at p for the given nodes, with the objects' occlusion.
  // With `components`, also the basis component of each node's light.
  void trace_nodes(const GeodesicDome& dome, const Eigen::Vector3d& p, const std::vector<std::uint32_t>& nodes,
                   bool shadowed, std::vector<Eigen::Vector3f>& radiance, std::vector<std::uint8_t>& blocked,
                   std::size_t* rays, std::vector<std::uint16_t>* components = nullptr) const;
  // kDistantEnvironment: the centre's radiance at the nodes, with the point's own
  // occlusion by the objects (traced from `origin`) when `shadowed`.
  void distant_view(std::size_t object, const Eigen::Vector3d& origin, const std::vector<std::uint32_t>& nodes,
                    std::vector<Eigen::Vector3f>& radiance, std::vector<std::uint8_t>& blocked,
                    std::vector<std::uint16_t>* components, bool shadowed, std::size_t* rays) const;
  // Σ weight(l) · L · ω over the nodes not blocked; with `split`, by the nodes' components.
  template <class Weight>
  static Eigen::Vector3d sum_nodes(const GeodesicDome& dome, const std::vector<std::uint32_t>& nodes,
                                   const std::vector<Eigen::Vector3f>& radiance, const std::vector<std::uint8_t>& blocked,
                                   const Weight& weight, const std::vector<std::uint16_t>* components,
                                   LightSplit* split);
  // The objects' bounding cones seen from `origin`, widened by `margin` radians.
  // A convex `on_object` (the point lies on its surface) casts no cone.
  std::vector<Cone> object_cones(const Eigen::Vector3d& origin, double margin,
                                 std::optional<std::size_t> on_object = std::nullopt) const;

  // kImportance: Σ weight(l) · L · S · ω over the bright patches and over the dim
  // light in every direction outside `skip` (the traced specular lobe), at a point p on
  // the object's surface, with weight(l) the per-channel factor (cos θ for irradiance).
  template <class Weight>
  // `exact`: where the weight varies too fast for a pooled cluster (the specular lobe).
  // With `model` (the weight is its Torrance-Sparrow weight towards v), the dim rest's
  // diffuse part comes from the tabulated irradiance and only its specular lobe is summed.
  Eigen::Vector3d importance_sum(std::size_t object, const Eigen::Vector3d& p, const Eigen::Vector3d& n, bool shadowed,
                                 const Weight& weight, const std::optional<Cone>& skip,
                                 const std::optional<Cone>& exact, std::size_t* rays, LightSplit* split = nullptr,
                                 const TorranceSparrow* model = nullptr, const Eigen::Vector3d& v = {}) const;

  // importance_sum's three parts, each adding to the point's sum in turn.
  struct ImportancePoint;
  template <class Weight>
  void add_bright_patches(ImportancePoint& at, const Weight& weight, const std::optional<Cone>& exact,
                          std::size_t* rays) const;
  template <class Weight>
  void add_dim_rest(ImportancePoint& at, const Weight& weight, const std::optional<Cone>& exact,
                    const TorranceSparrow* model, const Eigen::Vector3d& v) const;
  template <class Weight>
  void add_coarse_parallax(ImportancePoint& at, const Weight& weight, std::size_t* rays) const;

  // The table by importance (see blocked_irradiance): the sum over what the objects
  // block, or E1 unshadowed.
  Eigen::Vector3d table_importance(const Eigen::Vector3d& p, const Eigen::Vector3d& n, bool blocked_only,
                                   std::size_t* rays, LightSplit* split) const;

  const RadianceField& field_;
  const ObjectScene& objects_;
  GeodesicDome dome_;
  // When an object uses kImportance: the dim and the lobe domes.
  std::optional<GeodesicDome> dim_dome_;
  std::optional<GeodesicDome> lobe_dome_;
  std::vector<IrradianceMethod> methods_;
  const LightBasis* basis_ = nullptr;
  std::vector<Centre> centre_;
  // The object whose bright patches light the table by importance, if any.
  std::optional<std::size_t> table_object_;
  std::vector<std::unique_ptr<const Method>> per_object_;  // one per object, of its method
};

}  // namespace omnilux
