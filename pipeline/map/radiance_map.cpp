#include "pipeline/map/radiance_map.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>

#include "core/error.h"

namespace omnilux {

double FalloffCorrection::factor(double theta) const {
  const double t2 = theta * theta;
  double power = 1, log_factor = 0;
  for (double a : log_coefficients) {
    power *= t2;
    log_factor += a * power;
  }
  return std::exp(log_factor);
}

std::optional<Eigen::Vector3d> MapLamp::hit(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) const {
  const double denom = normal.dot(direction);
  if (!(std::abs(denom) > 1e-9)) return std::nullopt;
  const double t = normal.dot(point - origin) / denom;
  if (!(t > 0) || !std::isfinite(t)) return std::nullopt;
  return origin + t * direction;
}

std::optional<std::size_t> RadianceMap::lamp_at(const Eigen::Vector3d& point_world) const {
  if (lamps.empty() || fev1_lamp.empty() || !fev1) return std::nullopt;
  const auto px = fev1->project_world(point_world);
  if (!px) return std::nullopt;
  const int x = static_cast<int>(std::lround(px->x())), y = static_cast<int>(std::lround(px->y()));
  if (x < 0 || y < 0 || x >= fev1_lamp.cols || y >= fev1_lamp.rows) return std::nullopt;
  const std::uint16_t owner = fev1_lamp.at<std::uint16_t>(y, x);
  if (owner == 0 || owner > lamps.size()) return std::nullopt;
  return static_cast<std::size_t>(owner - 1);
}

std::optional<Eigen::Vector3f> RadianceMap::surface_radiance(const Eigen::Vector3d& point_world,
                                                             TriangleSource source) const {
  if (source != TriangleSource::kLamp) {
    if (const auto lamp = lamp_at(point_world)) {
      // Behind the lamp, a surface shows what is around it; at the lamp (within the
      // depth slack, where a triangle through the lamp's own corners lies), the lamp.
      const Eigen::Vector3d c1 = fev1->pose().position_m;
      const double range = (point_world - c1).norm();
      const auto on_lamp = lamps[*lamp].hit(c1, (point_world - c1) / range);
      if (on_lamp && range > (1 + kLampDepthSlack) * (*on_lamp - c1).norm()) return lamps[*lamp].background_rgb;
    }
  }
  return radiance_at(point_world);
}

bool MapBuildStats::warned(const std::string& name) const {
  return std::any_of(warnings.begin(), warnings.end(), [&](const MapWarning& w) { return w.name == name; });
}

std::optional<Eigen::Vector3f> sample_rgb(const cv::Mat& bgr, const cv::Mat& mask, const Eigen::Vector2d& pixel) {
  if (!(std::isfinite(pixel.x()) && std::isfinite(pixel.y()))) return std::nullopt;
  const double fx = std::floor(pixel.x());
  const double fy = std::floor(pixel.y());
  if (fx < -1 || fy < -1 || fx >= bgr.cols || fy >= bgr.rows) return std::nullopt;
  const int x0 = static_cast<int>(fx);
  const int y0 = static_cast<int>(fy);
  const double ax = pixel.x() - fx;
  const double ay = pixel.y() - fy;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double weight = 0;
  for (int dy = 0; dy < 2; ++dy) {
    const int y = y0 + dy;
    if (y < 0 || y >= bgr.rows) continue;
    for (int dx = 0; dx < 2; ++dx) {
      const int x = x0 + dx;
      if (x < 0 || x >= bgr.cols || mask.at<uchar>(y, x) == 0) continue;
      const double w = (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay);
      const cv::Vec3f& v = bgr.at<cv::Vec3f>(y, x);
      sum += w * Eigen::Vector3d(v[2], v[1], v[0]);
      weight += w;
    }
  }
  // A sample right on a valid pixel's far edge has weight 0 from it: treat as missing.
  constexpr double kMinWeight = 1e-9;
  if (weight < kMinWeight) return std::nullopt;
  return (sum / weight).cast<float>();
}

void scale_clipped_radiance(RadianceMap& map, const Eigen::Vector3d& factor) {
  if (map.fev1_clipped.empty() || map.fev1_radiance.empty()) return;
  map.fev1_radiance = map.fev1_radiance.clone();  // its Mat may be shared with the capture
  const cv::Vec3f bgr(static_cast<float>(factor[2]), static_cast<float>(factor[1]), static_cast<float>(factor[0]));
  for (int y = 0; y < map.fev1_radiance.rows; ++y) {
    auto* v = map.fev1_radiance.ptr<cv::Vec3f>(y);
    const auto* clipped = map.fev1_clipped.ptr<std::uint8_t>(y);
    for (int x = 0; x < map.fev1_radiance.cols; ++x) {
      if (clipped[x]) v[x] = v[x].mul(bgr);
    }
  }
  if (map.fev1) {
    for (std::size_t v = 0; v < map.vertices.size() && v < map.vertex_radiance_rgb.size(); ++v) {
      const auto pixel = map.fev1->project_world(map.vertices[v]);
      if (!pixel) continue;
      const int x = static_cast<int>(std::lround(pixel->x())), y = static_cast<int>(std::lround(pixel->y()));
      if (x < 0 || y < 0 || x >= map.fev1_clipped.cols || y >= map.fev1_clipped.rows) continue;
      if (map.fev1_clipped.at<std::uint8_t>(y, x)) map.vertex_radiance_rgb[v].array() *= factor.cast<float>().array();
    }
  }
  for (int c = 0; c < 3; ++c) map.stats.clipped_flux_factor[c] = factor[c];
}

std::optional<Eigen::Vector3f> RadianceMap::environment_radiance(const Eigen::Vector3d& direction_world) const {
  if (!fev1 || fev1_radiance.empty()) return std::nullopt;
  const auto pixel = fev1->project(fev1->pose().world_from_camera.transpose() * direction_world);
  if (!pixel) return std::nullopt;
  return sample_rgb(fev1_radiance, fev1_mask, *pixel);
}

std::optional<Eigen::Vector3f> RadianceMap::fev1_edge_radiance(double azimuth, double theta_from) const {
  if (!fev1 || fev1_radiance.empty()) return std::nullopt;
  // Steps of kHorizonStepPx along the radius of the image circle.
  const double px = 1.0 / std::max(fev1->intrinsics().f_px, 1.0);
  const double step = kHorizonStepPx * px, inset = kHorizonInsetPx * px;
  const double start = std::min(theta_from, fev1->theta_valid_max());
  const double c = std::cos(azimuth), s = std::sin(azimuth);
  auto at = [&](double theta) -> std::optional<Eigen::Vector3f> {
    const auto pixel = fev1->project(Eigen::Vector3d(std::sin(theta) * c, std::sin(theta) * s, std::cos(theta)));
    if (!pixel) return std::nullopt;
    return sample_rgb(fev1_radiance, fev1_mask, *pixel);
  };
  for (double theta = start; theta > 0; theta -= step) {
    if (!at(theta)) continue;
    // The first valid pixels are the image circle's rim, part lit: a few pixels inward.
    if (auto v = at(theta - inset)) return v;
    return at(theta);
  }
  return std::nullopt;
}

std::optional<Eigen::Vector2d> RadianceMap::fev1_polar(const Eigen::Vector3d& point_world) const {
  if (!fev1) return std::nullopt;
  const Eigen::Vector3d d = fev1->pose().world_from_camera.transpose() * (point_world - fev1->pose().position_m);
  if (!(d.norm() > 0)) return std::nullopt;
  return Eigen::Vector2d(std::atan2(d.y(), d.x()), std::atan2(std::hypot(d.x(), d.y()), d.z()));
}

std::optional<Eigen::Vector3f> RadianceMap::horizon_radiance(const Eigen::Vector3d& point_world) const {
  const auto polar = fev1_polar(point_world);
  if (!polar) return std::nullopt;
  return fev1_edge_radiance(polar->x(), polar->y());
}

void RadianceMap::check_consistent() const {
  auto bad = [](const std::string& field, const std::string& what) {
    throw Error(ErrorCode::kInvalidInput, "radiance map: " + field + ": " + what);
  };
  const auto nv = static_cast<int>(vertices.size());
  if (vertex_radiance_rgb.size() != vertices.size()) bad("vertex_radiance_rgb", "one per vertex expected");
  if (triangle_confidence.size() != triangles.size()) bad("triangle_confidence", "one per triangle expected");
  if (triangle_source.size() != triangles.size()) bad("triangle_source", "one per triangle expected");
  for (std::size_t i = 0; i < triangles.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (triangles[i][k] < 0 || triangles[i][k] >= nv) bad("triangles[" + std::to_string(i) + "]", "index out of range");
    }
  }
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    if (!vertices[i].allFinite()) bad("vertices[" + std::to_string(i) + "]", "not finite");
  }
  if (!fev1_radiance.empty()) {
    if (fev1_radiance.type() != CV_32FC3) bad("fev1_radiance", "expected CV_32FC3");
    if (fev1_mask.size() != fev1_radiance.size() || fev1_mask.type() != CV_8UC1) bad("fev1_mask", "expected CV_8UC1 of FEV1's size");
    if (!fev1) bad("fev1", "the camera of the radiance image is missing");
    if (fev1_radiance.cols != fev1->intrinsics().width || fev1_radiance.rows != fev1->intrinsics().height) {
      bad("fev1_radiance", "size differs from FEV1's intrinsics");
    }
  }
  if (!fev1_clipped.empty() && (fev1_clipped.type() != CV_8UC1 || fev1_clipped.size() != fev1_radiance.size())) {
    bad("fev1_clipped", "expected CV_8UC1 of FEV1's size");
  }
  if (!fev1_lamp.empty()) {
    if (fev1_lamp.type() != CV_16UC1 || fev1_lamp.size() != fev1_radiance.size()) bad("fev1_lamp", "expected CV_16UC1 of FEV1's size");
    double top = 0;
    cv::minMaxLoc(fev1_lamp, nullptr, &top);
    if (top > static_cast<double>(lamps.size())) bad("fev1_lamp", "names a lamp the map does not have");
  }
  for (std::size_t i = 0; i < lamps.size(); ++i) {
    const MapLamp& l = lamps[i];
    if (!l.point.allFinite() || !l.normal.allFinite() || std::abs(l.normal.norm() - 1) > 1e-6 ||
        !l.background_rgb.allFinite()) {
      bad("lamps[" + std::to_string(i) + "]", "not a plane with a finite radiance");
    }
  }
}

}  // namespace omnilux
