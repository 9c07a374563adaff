#include "render/spherical_harmonics.h"

#include <Eigen/Geometry>
#include <cmath>

#include <nlohmann/json.hpp>

#include "core/error.h"

namespace omnilux {
namespace {

// R&H's constants of Eq. 13.
constexpr double kC1 = 0.429043;
constexpr double kC2 = 0.511664;
constexpr double kC3 = 0.743125;
constexpr double kC4 = 0.886227;
constexpr double kC5 = 0.247708;

}  // namespace

std::array<double, 9> sh9_basis(const Eigen::Vector3d& d) {
  const double x = d.x(), y = d.y(), z = d.z();
  return {0.282095,
          0.488603 * y,
          0.488603 * z,
          0.488603 * x,
          1.092548 * x * y,
          1.092548 * y * z,
          0.315392 * (3 * z * z - 1),
          1.092548 * x * z,
          0.546274 * (x * x - y * y)};
}

void Sh9::accumulate(const Eigen::Vector3d& direction, const Eigen::Vector3d& radiance, double solid_angle) {
  const std::array<double, 9> y = sh9_basis(direction);
  for (int k = 0; k < 9; ++k) coefficients[k] += radiance * (y[k] * solid_angle);
}

Eigen::Vector3d Sh9::irradiance(const Eigen::Vector3d& n) const {
  const double x = n.x(), y = n.y(), z = n.z();
  const auto& L = coefficients;
  return kC1 * L[8] * (x * x - y * y) + kC3 * L[6] * z * z + kC4 * L[0] - kC5 * L[6] +
         2 * kC1 * (L[4] * x * y + L[7] * x * z + L[5] * y * z) + 2 * kC2 * (L[3] * x + L[1] * y + L[2] * z);
}

std::array<Eigen::Vector3d, 3> Sh9::band_norms() const {
  std::array<Eigen::Vector3d, 3> norms;
  norms.fill(Eigen::Vector3d::Zero());
  const int band_of[9] = {0, 1, 1, 1, 2, 2, 2, 2, 2};
  for (int k = 0; k < 9; ++k) norms[band_of[k]] += coefficients[k].cwiseAbs2();
  for (auto& n : norms) n = n.cwiseSqrt();
  return norms;
}

nlohmann::json Sh9::to_json() const {
  nlohmann::json j;
  j["order"] = kSh9Names;
  j["coefficients"] = nlohmann::json::array();
  for (const auto& c : coefficients) j["coefficients"].push_back({c.x(), c.y(), c.z()});
  return j;
}

Sh9 project_sh9(std::span<const Eigen::Vector3d> directions, std::span<const Eigen::Vector3d> radiance,
                std::span<const double> solid_angles) {
  if (radiance.size() != directions.size() || solid_angles.size() != directions.size()) {
    throw Error(ErrorCode::kInvalidArgument, "project_sh9: directions, radiance and solid angles differ in count");
  }
  Sh9 sh;
  for (std::size_t i = 0; i < directions.size(); ++i) sh.accumulate(directions[i], radiance[i], solid_angles[i]);
  return sh;
}

}  // namespace omnilux
