#include "pipeline/radiance_texture.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace omnilux {
namespace {

// Barycentric sample points per triangle: the centroid and one towards each corner.
constexpr std::array<std::array<double, 3>, 4> kSamples = {{
    {1.0 / 3, 1.0 / 3, 1.0 / 3},
    {2.0 / 3, 1.0 / 6, 1.0 / 6},
    {1.0 / 6, 2.0 / 3, 1.0 / 6},
    {1.0 / 6, 1.0 / 6, 2.0 / 3},
}};
// Residual floor relative to the FEV1 median luminance: dark noise is no disagreement.
constexpr double kResidualFloorRelMedian = 0.01;

double luminance(const Eigen::Vector3f& rgb) { return 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]; }

}  // namespace

void texture_and_confidence(const cv::Mat& fev2_radiance, const cv::Mat& fev2_mask, RadianceMap& map) {
  map.vertex_radiance_rgb.assign(map.vertices.size(), Eigen::Vector3f::Zero());
  for (std::size_t i = 0; i < map.vertices.size(); ++i) {
    if (auto v = map.radiance_at(map.vertices[i])) map.vertex_radiance_rgb[i] = *v;
  }

  std::vector<double> lum;
  for (const auto& v : map.vertex_radiance_rgb) {
    if (v.maxCoeff() > 0) lum.push_back(luminance(v));
  }
  double floor = 0;
  if (!lum.empty()) {
    std::nth_element(lum.begin(), lum.begin() + static_cast<std::ptrdiff_t>(lum.size() / 2), lum.end());
    floor = kResidualFloorRelMedian * lum[lum.size() / 2];
  }
  constexpr double kAbsoluteFloor = 1e-12;  // an all-black map still divides safely
  floor = std::max(floor, kAbsoluteFloor);

  map.triangle_confidence.assign(map.triangles.size(), 0.0f);
  double sum = 0;
  int measured = 0;
  for (std::size_t t = 0; t < map.triangles.size(); ++t) {
    if (!map.fev2 || fev2_radiance.empty()) break;
    const auto& tri = map.triangles[t];
    double residual = 0;
    int n = 0;
    for (const auto& w : kSamples) {
      const Eigen::Vector3d p =
          w[0] * map.vertices[tri[0]] + w[1] * map.vertices[tri[1]] + w[2] * map.vertices[tri[2]];
      const auto l1 = map.radiance_at(p);
      const auto px2 = map.fev2->project_world(p);
      if (!l1 || !px2) continue;
      const auto l2 = sample_rgb(fev2_radiance, fev2_mask, *px2);
      if (!l2) continue;
      const double y1 = luminance(*l1);
      const double y2 = luminance(*l2);
      residual += std::abs(y1 - y2) / (std::max(y1, y2) + floor);
      ++n;
    }
    if (n == 0) continue;
    residual /= n;
    const float confidence = static_cast<float>(std::clamp(1.0 - residual / kZeroConfidenceResidual, 0.0, 1.0));
    map.triangle_confidence[t] = confidence;
    if (map.triangle_source[t] == TriangleSource::kStereo) {
      sum += confidence;
      ++measured;
    }
  }
  map.stats.mean_confidence = measured > 0 ? sum / measured : 0;
}

}  // namespace omnilux
