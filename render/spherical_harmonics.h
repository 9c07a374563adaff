// Nine-coefficient spherical-harmonic irradiance (Ramamoorthi & Hanrahan 2001, "An
// Efficient Representation for Irradiance Environment Maps").
//
// The environment's radiance L(d) is projected on the real spherical harmonics of
// bands 0–2, L_lm = ∫ L(d) Y_lm(d) dω, and the irradiance of a surface with normal n
// follows from their Eq. 13:
//
//   E(n) = c1 L22 (x² - y²) + c3 L20 z² + c4 L00 - c5 L20
//          + 2 c1 (L2-2 xy + L21 xz + L2-1 yz) + 2 c2 (L11 x + L1-1 y + L10 z)
//
// which is within 3% (9% at worst) of the true irradiance for smooth lighting, and
// exact for its own band-limited part. Frame: the caller's (omnilux: the world, z up).
// Coefficients are ordered L00, L1-1, L10, L11, L2-2, L2-1, L20, L21, L22, each R, G, B.
#pragma once

#include <array>
#include <span>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>

namespace omnilux {

inline constexpr std::array<const char*, 9> kSh9Names = {"L00", "L1m1", "L10", "L11", "L2m2",
                                                         "L2m1", "L20", "L21", "L22"};

// Y_lm(d) for a unit direction, in the order above.
std::array<double, 9> sh9_basis(const Eigen::Vector3d& d);

struct Sh9 {
  Sh9() { coefficients.fill(Eigen::Vector3d::Zero()); }

  std::array<Eigen::Vector3d, 9> coefficients;  // R, G, B each

  // Adds L · Y(d) · ω: one sample of the projection integral.
  void accumulate(const Eigen::Vector3d& direction, const Eigen::Vector3d& radiance, double solid_angle);
  // Irradiance at a surface with unit normal n (R&H Eq. 13), R, G, B.
  Eigen::Vector3d irradiance(const Eigen::Vector3d& n) const;
  // Band powers per channel (sqrt of Σ_m L_lm²): invariant under rotation of the frame.
  std::array<Eigen::Vector3d, 3> band_norms() const;

  // {"order": [...], "coefficients": [[r, g, b], ...]}
  nlohmann::json to_json() const;
};

// Projection of a set of directions with radiance and solid angle (a dome, an
// environment map's pixels).
Sh9 project_sh9(std::span<const Eigen::Vector3d> directions, std::span<const Eigen::Vector3d> radiance,
                std::span<const double> solid_angles);

}  // namespace omnilux
