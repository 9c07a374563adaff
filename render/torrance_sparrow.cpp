#include "render/torrance_sparrow.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace omnilux {
namespace {

// ∫_0^{π/2} exp(-(θ/2)² / 2σ²) sin θ dθ · 2π by composite Simpson. The integrand is
// smooth; 4096 intervals resolve σ down to 0.005 rad to better than 1e-9 relative.
double lobe_integral(double sigma) {
  constexpr int kIntervals = 4096;
  const double h = (std::numbers::pi / 2) / kIntervals;
  auto f = [sigma](double theta) {
    const double g = theta / 2;
    return std::exp(-g * g / (2 * sigma * sigma)) * std::sin(theta);
  };
  double sum = f(0) + f(std::numbers::pi / 2);
  for (int k = 1; k < kIntervals; ++k) sum += f(k * h) * (k % 2 ? 4.0 : 2.0);
  return 2 * std::numbers::pi * sum * h / 3;
}

}  // namespace

TorranceSparrow::TorranceSparrow(const Material& material)
    : material_(material),
      normalisation_(1.0 / lobe_integral(material.sigma)),
      kd_(material.kd[0], material.kd[1], material.kd[2]),
      ks_(material.ks[0], material.ks[1], material.ks[2]) {
  // exp(-γ² / 2σ²) = kLobeCutoff at γ = σ √(2 ln(1 / kLobeCutoff)).
  const double gamma = material.sigma * std::sqrt(2 * std::log(1 / kLobeCutoff));
  cos_cutoff_ = gamma < std::numbers::pi ? std::cos(gamma) : -1;
}

double TorranceSparrow::diffuse_factor(const Eigen::Vector3d& n, const Eigen::Vector3d& l) const {
  return std::max(0.0, n.dot(l)) / std::numbers::pi;
}

double TorranceSparrow::specular_factor(const Eigen::Vector3d& n, const Eigen::Vector3d& v,
                                        const Eigen::Vector3d& l) const {
  const double cos_i = n.dot(l);
  const double cos_r = n.dot(v);
  if (cos_i <= 0 || cos_r <= 0) return 0;
  const Eigen::Vector3d h_sum = l + v;
  const double h_norm = h_sum.norm();
  if (h_norm <= 0) return 0;  // l = -v: both cannot be above the surface; kept for safety
  const double cos_gamma = std::clamp(n.dot(h_sum) / h_norm, -1.0, 1.0);
  if (cos_gamma < cos_cutoff_) return 0;
  const double gamma = std::acos(cos_gamma);
  const double sigma = material_.sigma;
  return normalisation_ * std::exp(-gamma * gamma / (2 * sigma * sigma)) / std::max(cos_r, kMinCosViewAngle);
}

Eigen::Vector3d TorranceSparrow::weight(const Eigen::Vector3d& n, const Eigen::Vector3d& v,
                                        const Eigen::Vector3d& l) const {
  if (n.dot(v) <= 0) return Eigen::Vector3d::Zero();
  Eigen::Vector3d w = kd_ * diffuse_factor(n, l);
  if (ks_.maxCoeff() > 0) w += ks_ * specular_factor(n, v, l);
  return w;
}

double TorranceSparrow::lobe_radius_rad(double fraction) const {
  return 2 * material_.sigma * std::sqrt(2 * std::log(1 / std::clamp(fraction, 1e-300, 1.0)));
}

Material shiny_metal_material() { return {.kd = {0.05, 0.05, 0.05}, .ks = {0.9, 0.9, 0.9}, .sigma = 0.05}; }
Material rough_metal_material() { return {.kd = {0.1, 0.1, 0.1}, .ks = {0.8, 0.8, 0.8}, .sigma = 0.25}; }
Material matte_material() { return {.kd = {0.8, 0.8, 0.8}, .ks = {0.0, 0.0, 0.0}, .sigma = 0.3}; }

}  // namespace omnilux
