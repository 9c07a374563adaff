#include "pipeline/map/map_lamps.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "pipeline/map/delaunay.h"

namespace omnilux {
namespace {

// A lamp's pixels: its blob grown by this much, so that the partly covered pixels at its
// edge are its own too.
constexpr int kLampMarginPx = 1;
// The radiance around a lamp: the median over a ring this far outside its pixels.
constexpr int kBackgroundInnerPx = 2;
constexpr int kBackgroundOuterPx = 6;
// The outline of a lamp's pixels is simplified to this tolerance for its polygon; a grid
// of points this far apart fills its inside, so that large panes stay flat triangles.
constexpr double kOutlineTolerancePx = 0.75;
constexpr int kInteriorStepPx = 12;
// Points spread less than this across the lamp's long axis (relative to along it) are a
// line: a strip's ends. Its plane then holds the line and faces C1.
constexpr double kLineLikeRatio = 0.1;
// A lamp's points lie within this share of their range of its plane (a few pixels of
// triangulation error at the lab's distances).
constexpr double kLampPlaneTolRel = 0.02;
// A plane that C1's rays to the lamp meet more grazing than this (cosine) is not the
// lamp's face: the points were too few or too noisy; it faces C1 instead.
constexpr double kMinFacing = 0.15;

// The plane through the points: the least-squares one, a strip's line facing C1, or,
// for one point, the plane facing C1.
MapLamp fit_plane(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& c1) {
  MapLamp lamp;
  lamp.points = static_cast<int>(points.size());
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : points) centre += p;
  centre /= static_cast<double>(points.size());
  lamp.point = centre;
  const Eigen::Vector3d towards_c1 = (c1 - centre).normalized();
  lamp.normal = towards_c1;
  if (points.size() < 2) return lamp;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& p : points) scatter += (p - centre) * (p - centre).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  const Eigen::Vector3d spread = eig.eigenvalues().cwiseMax(0).cwiseSqrt();  // increasing
  const Eigen::Vector3d axis = eig.eigenvectors().col(2);
  Eigen::Vector3d normal;
  if (points.size() == 2 || spread[1] < kLineLikeRatio * spread[2]) {
    normal = towards_c1 - towards_c1.dot(axis) * axis;  // holds the line, faces C1
  } else {
    normal = eig.eigenvectors().col(0);
  }
  if (!(normal.norm() > 0)) return lamp;
  normal.normalize();
  if (normal.dot(towards_c1) < 0) normal = -normal;
  if (normal.dot(towards_c1) >= kMinFacing) lamp.normal = normal;
  return lamp;
}

// The plane of the points, the ones that do not lie in it (further than
// kLampPlaneTolRel of their range from C1: a bad match, another thing's corner in the
// same blob) dropped worst first, down to three (which any plane holds). Empty when
// more than a third of them had to go: they agree on no one plane, two things share the
// blob.
std::optional<MapLamp> fit_consistent_plane(std::vector<Eigen::Vector3d> points, const Eigen::Vector3d& c1) {
  const std::size_t given = points.size();
  const auto off_plane = [&](const MapLamp& lamp, const Eigen::Vector3d& p) {
    return std::abs(lamp.normal.dot(p - lamp.point)) / (p - c1).norm();
  };
  while (true) {
    const MapLamp lamp = fit_plane(points, c1);
    double worst_rel = 0;
    for (const auto& p : points) worst_rel = std::max(worst_rel, off_plane(lamp, p));
    if (worst_rel <= kLampPlaneTolRel || points.size() <= 3) {
      if (3 * (given - points.size()) > given) return std::nullopt;
      return lamp;
    }
    // The worst is the one furthest from the plane of the others (a plane through all
    // of them leans towards a bad one and can make a good one look worse).
    std::size_t worst = 0;
    double worst_alone = -1;
    for (std::size_t i = 0; i < points.size(); ++i) {
      std::vector<Eigen::Vector3d> others = points;
      others.erase(others.begin() + static_cast<std::ptrdiff_t>(i));
      const double rel = off_plane(fit_plane(others, c1), points[i]);
      if (rel > worst_alone) worst_alone = rel, worst = i;
    }
    points.erase(points.begin() + static_cast<std::ptrdiff_t>(worst));
  }
}

// The median of each channel of `radiance` (B, G, R) over `where`, as R, G, B.
std::optional<Eigen::Vector3f> median_rgb(const cv::Mat& radiance, const cv::Mat& where) {
  std::vector<float> c[3];
  for (int y = 0; y < radiance.rows; ++y) {
    const auto* m = where.ptr<uchar>(y);
    const auto* v = radiance.ptr<cv::Vec3f>(y);
    for (int x = 0; x < radiance.cols; ++x) {
      if (!m[x]) continue;
      for (int k = 0; k < 3; ++k) c[k].push_back(v[x][k]);
    }
  }
  if (c[0].empty()) return std::nullopt;
  Eigen::Vector3f out;
  for (int k = 0; k < 3; ++k) {
    auto mid = c[k].begin() + static_cast<std::ptrdiff_t>(c[k].size() / 2);
    std::nth_element(c[k].begin(), mid, c[k].end());
    out[2 - k] = *mid;
  }
  return out;
}

cv::Mat grown(const cv::Mat& region, int px) {
  cv::Mat out;
  cv::dilate(region, out, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * px + 1, 2 * px + 1}));
  return out;
}

}  // namespace

void add_lamps(const std::vector<Feature>& f1, const std::vector<StereoPoint>& matches, const cv::Mat& blob_labels,
               const cv::Mat& radiance, const cv::Mat& mask, RadianceMap& map, MapBuildStats& stats) {
  if (!map.fev1 || blob_labels.empty()) return;
  const FisheyeCamera& camera = *map.fev1;
  const Eigen::Vector3d c1 = camera.pose().position_m;
  // By blob label: its corners' points, and its centroid's. A strip's or a window's
  // image centroid is no one point of it (its two views' centroids are of different
  // parts): a lamp with corners is fitted to them alone.
  std::map<int, std::vector<Eigen::Vector3d>> points, centroids;
  for (const StereoPoint& m : matches) {
    const Feature& f = f1[static_cast<std::size_t>(m.feature1)];
    if (f.blob <= 0 || !m.point.allFinite()) continue;
    (f.kind == FeatureKind::kBlobCorner ? points : centroids)[f.blob].push_back(m.point);
  }
  for (auto& [blob, c] : centroids) {
    if (points[blob].empty()) points[blob] = c;
  }
  std::erase_if(points, [&](const auto& p) { return p.second.empty(); });
  if (points.empty()) return;

  cv::Mat all_blobs = blob_labels > 0;
  cv::Mat owner = cv::Mat::zeros(blob_labels.size(), CV_16UC1);
  const auto ray_of = [&](const Eigen::Vector2d& px) { return camera.ray(px); };
  struct Region {
    cv::Mat pixels;  // CV_8UC1
  };
  std::vector<Region> regions;
  for (const auto& [label, pts] : points) {
    if (map.lamps.size() >= std::numeric_limits<std::uint16_t>::max()) break;
    std::optional<MapLamp> fitted = fit_consistent_plane(pts, c1);
    if (!fitted) {
      ++stats.lamps_inconsistent;
      continue;
    }
    MapLamp lamp = *fitted;

    cv::Mat region = grown(blob_labels == label, kLampMarginPx) & mask & (owner == 0);
    if (cv::countNonZero(region) == 0) continue;
    // Every pixel of it must meet the plane in front of C1, or the plane faces C1.
    bool meets = true;
    for (int y = 0; y < region.rows && meets; ++y) {
      const auto* m = region.ptr<uchar>(y);
      for (int x = 0; x < region.cols && meets; ++x) {
        if (!m[x]) continue;
        const auto r = ray_of({x, y});
        meets = r && lamp.hit(r->origin, r->direction).has_value();
      }
    }
    if (!meets) lamp = fit_plane({lamp.point}, c1);
    const cv::Mat ring = grown(region, kBackgroundOuterPx) & ~grown(region, kBackgroundInnerPx) & mask & ~all_blobs;
    lamp.background_rgb = median_rgb(radiance, ring).value_or(Eigen::Vector3f::Zero());
    map.lamps.push_back(lamp);
    owner.setTo(static_cast<std::uint16_t>(map.lamps.size()), region);
    regions.push_back({region});
  }
  map.fev1_lamp = owner;

  // Stereo triangles in front of a lamp they lie across.
  const auto in_front = [&](const Eigen::Vector3i& t) {
    const Eigen::Vector3d& a = map.vertices[t[0]];
    const Eigen::Vector3d& b = map.vertices[t[1]];
    const Eigen::Vector3d& c = map.vertices[t[2]];
    for (const Eigen::Vector3d& w : {Eigen::Vector3d(1.0 / 3, 1.0 / 3, 1.0 / 3), Eigen::Vector3d(0.6, 0.2, 0.2),
                                     Eigen::Vector3d(0.2, 0.6, 0.2), Eigen::Vector3d(0.2, 0.2, 0.6)}) {
      const Eigen::Vector3d p = w[0] * a + w[1] * b + w[2] * c;
      const auto lamp = map.lamp_at(p);
      if (!lamp) continue;
      const Eigen::Vector3d d = (p - c1).normalized();
      const auto on_lamp = map.lamps[*lamp].hit(c1, d);
      if (on_lamp && (p - c1).norm() < (1 - kLampDepthSlack) * (*on_lamp - c1).norm()) return true;
    }
    return false;
  };
  std::vector<Eigen::Vector3i> kept;
  std::vector<TriangleSource> kept_source;
  for (std::size_t t = 0; t < map.triangles.size(); ++t) {
    if (map.triangle_source[t] == TriangleSource::kStereo && in_front(map.triangles[t])) {
      ++stats.triangles_before_lamps;
      continue;
    }
    kept.push_back(map.triangles[t]);
    kept_source.push_back(map.triangle_source[t]);
  }
  map.triangles = std::move(kept);
  map.triangle_source = std::move(kept_source);
  stats.triangles_stereo -= stats.triangles_before_lamps;

  // Each lamp's own triangles: its outline and a grid inside, on its plane.
  for (std::size_t k = 0; k < regions.size(); ++k) {
    const MapLamp& lamp = map.lamps[k];
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(regions[k].pixels.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    std::vector<Eigen::Vector2d> pixels;
    for (const auto& contour : contours) {
      std::vector<cv::Point> outline;
      cv::approxPolyDP(contour, outline, kOutlineTolerancePx, true);
      for (const cv::Point& p : outline) pixels.emplace_back(p.x, p.y);
    }
    const cv::Rect box = cv::boundingRect(regions[k].pixels);
    for (int y = box.y + kInteriorStepPx / 2; y < box.y + box.height; y += kInteriorStepPx) {
      for (int x = box.x + kInteriorStepPx / 2; x < box.x + box.width; x += kInteriorStepPx) {
        if (regions[k].pixels.at<uchar>(y, x)) pixels.emplace_back(x, y);
      }
    }
    std::vector<int> vertex(pixels.size(), -1);
    for (std::size_t i = 0; i < pixels.size(); ++i) {
      const auto r = ray_of(pixels[i]);
      const auto p = r ? lamp.hit(r->origin, r->direction) : std::nullopt;
      if (!p) continue;
      vertex[i] = static_cast<int>(map.vertices.size());
      map.vertices.push_back(*p);
    }
    for (const Eigen::Vector3i& t : delaunay_triangulation(pixels)) {
      if (vertex[t[0]] < 0 || vertex[t[1]] < 0 || vertex[t[2]] < 0) continue;
      const Eigen::Vector2d centre = (pixels[t[0]] + pixels[t[1]] + pixels[t[2]]) / 3;
      const int cx = static_cast<int>(std::lround(centre.x())), cy = static_cast<int>(std::lround(centre.y()));
      if (!regions[k].pixels.at<uchar>(cy, cx)) continue;  // across a concave outline
      Eigen::Vector3i tri(vertex[t[0]], vertex[t[1]], vertex[t[2]]);
      // Counter-clockwise seen from C1, as every triangle of the map.
      const Eigen::Vector3d& a = map.vertices[tri[0]];
      if ((map.vertices[tri[1]] - a).cross(map.vertices[tri[2]] - a).dot(c1 - a) < 0) std::swap(tri[1], tri[2]);
      map.triangles.push_back(tri);
      map.triangle_source.push_back(TriangleSource::kLamp);
      ++stats.triangles_lamp;
    }
  }
  stats.lamps = static_cast<int>(map.lamps.size());
}

}  // namespace omnilux
