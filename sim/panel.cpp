#include "sim/panel.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

namespace omnilux {
namespace {

const std::array<float, 256>& srgb_table() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) {
      const double c = i / 255.0;
      t[i] = static_cast<float>(c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4));
    }
    return t;
  }();
  return table;
}

// Bilinear lookup at (U, V) of an image laid out with row 0 at V = 1, clamped at the
// edges. `fetch(x, y)` reads one texel.
template <class Fetch>
auto bilinear(int cols, int rows, double u, double v, Fetch fetch) -> decltype(fetch(0, 0)) {
  const double x = std::clamp(u * cols - 0.5, 0.0, cols - 1.0);
  const double y = std::clamp((1.0 - v) * rows - 0.5, 0.0, rows - 1.0);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, cols - 1), y1 = std::min(y0 + 1, rows - 1);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  // Returned as the texel type, so an Eigen expression is evaluated before its operands go.
  return (fetch(x0, y0) * (1 - fx) + fetch(x1, y0) * fx) * (1 - fy) +
         (fetch(x0, y1) * (1 - fx) + fetch(x1, y1) * fx) * fy;
}

}  // namespace

float srgb_decode(std::uint8_t code) { return srgb_table()[code]; }

Eigen::Vector3f Panel::reflectance(double u, double v) const {
  if (albedo_texture.empty()) return albedo;
  const auto& table = srgb_table();
  const cv::Mat& t = albedo_texture;
  const Eigen::Vector3f texel = bilinear(t.cols, t.rows, u, v, [&](int x, int y) {
    const auto& p = t.at<cv::Vec3b>(y, x);
    return Eigen::Vector3f(table[p[2]], table[p[1]], table[p[0]]);
  });
  return albedo.cwiseProduct(texel);
}

Eigen::Vector3f Panel::emitted(double u, double v) const {
  if (kind == PanelKind::kSurface) return Eigen::Vector3f::Zero();
  if (emission_mask.empty()) return emission;
  const cv::Mat& m = emission_mask;
  const float w = bilinear(m.cols, m.rows, u, v, [&](int x, int y) { return m.at<std::uint8_t>(y, x) / 255.0f; });
  return emission * w;
}

Eigen::Vector3f Panel::irradiance_at(double u, double v) const {
  if (irradiance.empty()) return Eigen::Vector3f::Zero();
  const cv::Mat& e = irradiance;
  return bilinear(e.cols, e.rows, u, v, [&](int x, int y) {
    const auto& p = e.at<cv::Vec3f>(y, x);
    return Eigen::Vector3f(p[2], p[1], p[0]);
  });
}

Eigen::Vector3f Panel::reflected(double u, double v) const {
  if (!reflects() || irradiance.empty()) return Eigen::Vector3f::Zero();
  return reflectance(u, v).cwiseProduct(irradiance_at(u, v)) * static_cast<float>(std::numbers::inv_pi);
}

Eigen::Vector2d panel_uv(int primitive, float b1, float b2) {
  // Triangle 0 = (o, o+u, o+u+v): p = o + (b1+b2)·u + b2·v.
  // Triangle 1 = (o, o+u+v, o+v): p = o + b1·u + (b1+b2)·v.
  if (primitive == 0) return {static_cast<double>(b1) + b2, b2};
  return {b1, static_cast<double>(b1) + b2};
}

void panel_triangles(const Panel& panel, Eigen::Vector3f vertices[4], Eigen::Vector3i triangles[2]) {
  vertices[0] = panel.origin.cast<float>();
  vertices[1] = (panel.origin + panel.edge_u).cast<float>();
  vertices[2] = (panel.origin + panel.edge_u + panel.edge_v).cast<float>();
  vertices[3] = (panel.origin + panel.edge_v).cast<float>();
  triangles[0] = {0, 1, 2};
  triangles[1] = {0, 2, 3};
}

}  // namespace omnilux
