#include "render/photometric_link.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "render/light_integrator.h"
#include "render/map_radiance_field.h"

namespace omnilux {

BoardIrradiance BoardIrradiance::uniform(const Eigen::Vector2d& half_extent_m, const Eigen::Vector3d& e) {
  BoardIrradiance b;
  b.half_extent_m = half_extent_m;
  b.grid.fill(e);
  return b;
}

Eigen::Vector3d BoardIrradiance::at(const Eigen::Vector2d& xy) const {
  // Grid coordinates in [0, 2].
  auto coordinate = [](double v, double half) { return half > 0 ? std::clamp(v / half + 1, 0.0, 2.0) : 1.0; };
  const double u = coordinate(xy.x(), half_extent_m.x()), v = coordinate(xy.y(), half_extent_m.y());
  const int i = std::min(static_cast<int>(u), 1), j = std::min(static_cast<int>(v), 1);
  const double fu = u - i, fv = v - j;
  return (1 - fv) * ((1 - fu) * grid[3 * j + i] + fu * grid[3 * j + i + 1]) +
         fv * ((1 - fu) * grid[3 * (j + 1) + i] + fu * grid[3 * (j + 1) + i + 1]);
}

BoardIrradiance map_board_irradiance(const RadianceMap& map, const Eigen::Vector2d& half_extent_m) {
  BoardIrradiance b;
  b.half_extent_m = half_extent_m;
  // The centre first: its view sets the threshold between patches and dome.
  std::vector<Eigen::Vector3d> points = {Eigen::Vector3d::Zero()};
  std::vector<int> index = {4};
  for (int j = 0; j < 3; ++j) {
    for (int i = 0; i < 3; ++i) {
      if (3 * j + i == 4) continue;
      points.emplace_back((i - 1) * half_extent_m.x(), (j - 1) * half_extent_m.y(), 0);
      index.push_back(3 * j + i);
    }
  }
  const std::vector<Eigen::Vector3d> e = importance_irradiance(MapRadianceField(map), points, Eigen::Vector3d::UnitZ());
  for (std::size_t k = 0; k < e.size(); ++k) b.grid[index[k]] = e[k];
  return b;
}

Result<PhotometricLink> photometric_link_from_board(const cv::Mat& frame, const ResponseLut& response,
                                                    const TsaiCamera& viewport, double albedo,
                                                    const BoardIrradiance& irradiance) {
  if (frame.type() != CV_8UC3) return fail(ErrorCode::kInvalidArgument, "photometric link: the frame is not 8-bit BGR");
  if (!std::all_of(irradiance.grid.begin(), irradiance.grid.end(), [](const Eigen::Vector3d& e) { return e.minCoeff() > 0; })) {
    return fail(ErrorCode::kInvalidInput, "photometric link: the map gives no light on the board (E <= 0)");
  }
  const Eigen::Vector2d& half = irradiance.half_extent_m;
  std::vector<cv::Point> outline;
  for (const auto& [sx, sy] : {std::pair{-1, -1}, std::pair{1, -1}, std::pair{1, 1}, std::pair{-1, 1}}) {
    const Eigen::Vector2d px = viewport.project(Eigen::Vector3d(sx * half.x(), sy * half.y(), 0));
    if (!px.allFinite()) return fail(ErrorCode::kInvalidInput, "photometric link: the board is behind the viewport camera");
    outline.emplace_back(static_cast<int>(std::lround(px.x())), static_cast<int>(std::lround(px.y())));
  }
  cv::Mat mask = cv::Mat::zeros(frame.size(), CV_8UC1);
  cv::fillConvexPoly(mask, outline, cv::Scalar(255));
  // Per board pixel and channel: V / (ρ E(p) / π), the scale that pixel alone gives.
  std::array<std::vector<float>, 3> scale;
  for (int y = 0; y < frame.rows; ++y) {
    const cv::Vec3b* row = frame.ptr<cv::Vec3b>(y);
    const std::uint8_t* m = mask.ptr<std::uint8_t>(y);
    for (int x = 0; x < frame.cols; ++x) {
      if (!m[x]) continue;
      const Ray ray = viewport.ray_through_pixel({x, y});
      if (!(std::abs(ray.direction.z()) > 0)) continue;
      const Eigen::Vector3d p = ray.at(-ray.origin.z() / ray.direction.z());
      const Eigen::Vector3d e = irradiance.at(p.head<2>());
      for (int c = 0; c < 3; ++c) {
        const std::uint8_t code = row[x][2 - c];  // R, G, B
        // A saturated code says nothing of the scale but that it is larger.
        scale[c].push_back(code == 255 ? std::numeric_limits<float>::infinity()
                                       : static_cast<float>(response.to_linear(code) / (albedo * e[c] / std::numbers::pi)));
      }
    }
  }
  PhotometricLink link;
  link.pixels = static_cast<int>(scale[0].size());
  if (link.pixels < kMinBoardPixels) {
    return fail(ErrorCode::kInvalidInput, "photometric link: the board covers " + std::to_string(link.pixels) +
                                              " pixels of the viewport (at least " + std::to_string(kMinBoardPixels) +
                                              " needed)");
  }
  link.board_irradiance = irradiance.centre();
  for (int c = 0; c < 3; ++c) {
    std::vector<float>& v = scale[c];
    const auto top = v.begin() + static_cast<std::ptrdiff_t>(kBoardWhitePercentile * (v.size() - 1));
    std::nth_element(v.begin(), top, v.end());
    if (!std::isfinite(*top) || !(*top > 0)) {
      return fail(ErrorCode::kInvalidInput, std::string("photometric link: the board's white is ") +
                                                (*top > 0 ? "saturated" : "black") + " in the viewport frame");
    }
    const float floor = static_cast<float>(kBoardWhiteFraction) * *top;
    const auto white_end = std::partition(v.begin(), v.end(), [&](float s) { return s >= floor; });
    const auto white = static_cast<std::size_t>(white_end - v.begin());
    const auto median = v.begin() + static_cast<std::ptrdiff_t>(white / 2);
    std::nth_element(v.begin(), median, white_end);
    if (!std::isfinite(*median)) {
      return fail(ErrorCode::kInvalidInput, "photometric link: the board's white is saturated in the viewport frame");
    }
    if (c == 1) link.white_pixels = static_cast<int>(white);
    link.scale[c] = *median;
    link.board_linear[c] = *median * albedo * link.board_irradiance[c] / std::numbers::pi;
  }
  return link;
}

std::pair<BoardIrradiance, BoardIrradiance> map_board_irradiance_split(const RadianceMap& map,
                                                                       const Eigen::Vector2d& half_extent_m) {
  const BoardIrradiance at_bound = map_board_irradiance(map, half_extent_m);
  BoardIrradiance unclipped = at_bound, clipped = BoardIrradiance::uniform(half_extent_m, Eigen::Vector3d::Zero());
  if (map.fev1_clipped.empty() || cv::countNonZero(map.fev1_clipped) == 0) return {unclipped, clipped};
  // Irradiance is linear in the radiance: twice the clipped pixels' adds E_c once more.
  RadianceMap doubled = map;
  doubled.fev1_radiance = map.fev1_radiance.clone();
  cv::add(doubled.fev1_radiance, map.fev1_radiance, doubled.fev1_radiance, map.fev1_clipped);
  const BoardIrradiance twice = map_board_irradiance(doubled, half_extent_m);
  for (std::size_t k = 0; k < at_bound.grid.size(); ++k) {
    clipped.grid[k] = (twice.grid[k] - at_bound.grid[k]).cwiseMax(0.0);
    unclipped.grid[k] = at_bound.grid[k] - clipped.grid[k];
  }
  return {unclipped, clipped};
}

Eigen::Vector3d link_sensitivity(const PhotometricLink& link, double board_exposure) {
  if (!(board_exposure > 0)) return Eigen::Vector3d::Zero();
  return Eigen::Vector3d(link.scale[0], link.scale[1], link.scale[2]) / board_exposure;
}

Eigen::Vector3d clipped_flux_factor(const PhotometricLink& at_bound, const Eigen::Vector3d& expected_scale,
                                    const BoardIrradiance& unclipped, const BoardIrradiance& clipped) {
  Eigen::Vector3d f = Eigen::Vector3d::Ones();
  const Eigen::Vector3d& ec = clipped.centre();
  const Eigen::Vector3d eb = unclipped.centre() + ec;
  for (int c = 0; c < 3; ++c) {
    // A channel the clipped pixels add next to nothing to is measured in it.
    constexpr double kNoClippedShare = 1e-6;
    if (!(ec[c] > kNoClippedShare * eb[c]) || !(expected_scale[c] > 0)) continue;
    f[c] = 1 + (at_bound.scale[c] / expected_scale[c] - 1) * eb[c] / ec[c];
  }
  return f;
}

}  // namespace omnilux
