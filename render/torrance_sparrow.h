// The simplified Torrance–Sparrow reflection model of the paper's Eq. 15, summed over
// the nodes of a geodesic dome:
//
//   L_r(v) = Σ_i [ kd/π · cos θi + ks · N(σ) · exp(-γi² / 2σ²) / cos θr ] · S_i · L_i · ω_i
//
// θi: angle between the normal n and the light direction l_i; θr: between n and the
// view direction v; γi: between n and the half vector of l_i and v; S_i: 1 when node i
// is not shadowed by a virtual object, 0 when it is; L_i, ω_i: radiance and solid
// angle of node i. The paper leaves the scale of its coefficients open; here kd is the
// diffuse albedo (hence 1/π) and N(σ) makes ks the specular albedo at normal incidence,
// so kd + ks <= 1 (what ObjectOptions::validate asks) conserves energy there.
//
// 1/cos θr diverges at grazing view: it is evaluated as 1 / max(cos θr,
// kMinCosViewAngle). Directions below the surface (cos θi <= 0 or cos θr <= 0)
// reflect nothing.
#pragma once

#include <Eigen/Core>

#include "render/object_options.h"

namespace omnilux {

// cos θr is not taken below this (θr ≈ 87.1°): the specular gain stays under 20.
inline constexpr double kMinCosViewAngle = 0.05;

// The specular lobe's factor below this fraction of its peak is 0.
inline constexpr double kLobeCutoff = 1e-12;

class TorranceSparrow {
 public:
  explicit TorranceSparrow(const Material& material);

  const Material& material() const { return material_; }
  // N(σ): 1 / ∫ exp(-(θv/2)² / 2σ²) dω_v over the hemisphere of view directions.
  double lobe_normalisation() const { return normalisation_; }

  // Per-channel factor f with L_r += f · L_i · ω_i for one unshadowed node. n, v and l
  // are unit vectors; v and l point away from the surface.
  Eigen::Vector3d weight(const Eigen::Vector3d& n, const Eigen::Vector3d& v, const Eigen::Vector3d& l) const;
  // The diffuse and the specular part of weight() separately, without the colours:
  // weight = kd · diffuse + ks · specular.
  double diffuse_factor(const Eigen::Vector3d& n, const Eigen::Vector3d& l) const;
  double specular_factor(const Eigen::Vector3d& n, const Eigen::Vector3d& v, const Eigen::Vector3d& l) const;

  // Fraction of the specular lobe's weight (at the mirror direction) below which a
  // direction is outside the lobe, and the lobe's angular radius about the mirror
  // direction in light space: 2·σ·sqrt(2 ln(1 / fraction)) (γ is half the angle
  // between l and the mirror direction, to first order).
  double lobe_radius_rad(double fraction) const;

 private:
  Material material_;
  double normalisation_ = 0;
  // cos γ below which the lobe is under kLobeCutoff of its peak: taken as 0, without
  // the acos and the exp.
  double cos_cutoff_ = -1;
  Eigen::Vector3d kd_;
  Eigen::Vector3d ks_;
};

// The paper's three test materials (Section IV): a shiny and a rough metal, and a matte
// surface. Grey; kd + ks <= 1.
Material shiny_metal_material();
Material rough_metal_material();
Material matte_material();

}  // namespace omnilux
