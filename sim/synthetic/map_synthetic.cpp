#include "sim/synthetic/map_synthetic.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace omnilux {

double SyntheticRoom::hit_distance(const Ray& ray) const {
  double best = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (ray.direction[a] == 0) continue;
    const double bound = ray.direction[a] > 0 ? max_m[a] : min_m[a];
    const double t = (bound - ray.origin[a]) / ray.direction[a];
    if (t > 0) best = std::min(best, t);
  }
  return best;
}

cv::Vec3f SyntheticRoom::radiance_at(const Eigen::Vector3d& p) const {
  constexpr double kOnFace = 1e-9;
  if (std::abs(p.z() - max_m.z()) < kOnFace && p.x() >= lamp_m[0] && p.x() <= lamp_m[1] && p.y() >= lamp_m[2] &&
      p.y() <= lamp_m[3]) {
    return {lamp_radiance, lamp_radiance, lamp_radiance};
  }
  // Checker on every face (the cell index sums over all three coordinates, which on a
  // face is a 2D checker), tinted per face so that the walls differ.
  const auto cell = [&](double v) { return static_cast<long>(std::floor(v / cell_m)); };
  const bool dark = ((cell(p.x()) + cell(p.y()) + cell(p.z())) & 1) != 0;
  int face = 0;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(p[a] - min_m[a]) < kOnFace) face = 2 * a;
    if (std::abs(p[a] - max_m[a]) < kOnFace) face = 2 * a + 1;
  }
  const float base = dark ? 0.25f : 0.9f;
  const float tint = 0.8f + 0.07f * static_cast<float>(face);
  return {base * tint, base, base * (1.6f - tint)};
}

double SyntheticRoom::surface_distance(const Eigen::Vector3d& p) const {
  double d = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) d = std::min({d, std::abs(p[a] - min_m[a]), std::abs(p[a] - max_m[a])});
  return d;
}

std::vector<Eigen::Vector3d> SyntheticRoom::lamp_corners() const {
  const double z = max_m.z();
  return {{lamp_m[0], lamp_m[2], z}, {lamp_m[1], lamp_m[2], z}, {lamp_m[1], lamp_m[3], z}, {lamp_m[0], lamp_m[3], z}};
}

cv::Mat SyntheticRoom::render(const FisheyeCamera& camera, const LensFalloff& falloff, double noise_rel,
                              unsigned seed) const {
  const auto& in = camera.intrinsics();
  cv::Mat image(in.height, in.width, CV_32FC3, cv::Scalar::all(0));
  const int super = std::max(1, supersample);
  for (int y = 0; y < in.height; ++y) {
    for (int x = 0; x < in.width; ++x) {
      cv::Vec3f sum(0, 0, 0);
      int n = 0;
      for (int sy = 0; sy < super; ++sy) {
        for (int sx = 0; sx < super; ++sx) {
          const Eigen::Vector2d px(x + (sx + 0.5) / super - 0.5, y + (sy + 0.5) / super - 0.5);
          const auto ray = camera.ray(px);
          if (!ray) continue;
          const double t = hit_distance(*ray);
          if (!std::isfinite(t)) continue;
          sum += radiance_at(ray->at(t));
          ++n;
        }
      }
      if (n > 0) image.at<cv::Vec3f>(y, x) = sum / static_cast<float>(super * super);
    }
  }
  const cv::Mat response = falloff.response_map(camera);
  std::vector<cv::Mat> channels;
  cv::split(image, channels);
  for (auto& c : channels) cv::multiply(c, response, c);
  cv::merge(channels, image);
  if (noise_rel > 0) {
    std::mt19937 rng(seed);
    std::normal_distribution<float> g(0.0f, static_cast<float>(noise_rel));
    for (auto it = image.begin<cv::Vec3f>(); it != image.end<cv::Vec3f>(); ++it) {
      for (int c = 0; c < 3; ++c) (*it)[c] = std::max(0.0f, (*it)[c] * (1 + g(rng)));
    }
  }
  return image;
}

}  // namespace omnilux
