// `omnilux bench map`: the radiance-map build, timed per stage, with its accuracy against
// the truth of a synthetic room (checkered walls, a ceiling lamp): match precision and
// recall, lamp-corner error, room-size error and the irradiance on the table.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "bench/stages.h"
#include "core/error.h"
#include "pipeline/map_builder.h"
#include "pipeline/map_synthetic.h"

namespace omnilux::bench {
namespace {

// Two rays see the same surface point when their true hits are this close, relative to
// the range: well above the subpixel localisation error, well below a checker cell.
constexpr double kSamePointRel = 0.01;
// Cosine-weighted directions per table point for the irradiance (a stratified grid).
constexpr int kIrradianceSamplesPerSide = 48;

struct Truth {
  const SyntheticRoom& room;
  Eigen::Vector3d hit(const FisheyeCamera& cam, const Eigen::Vector2d& px) const {
    const auto r = cam.ray(px);
    if (!r) return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
    return r->at(room.hit_distance(*r));
  }
};

// Möller–Trumbore over every triangle: the nearest hit distance, or infinity.
double mesh_hit(const RadianceMap& map, const Ray& ray) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& t : map.triangles) {
    const Eigen::Vector3d& a = map.vertices[t[0]];
    const Eigen::Vector3d e1 = map.vertices[t[1]] - a, e2 = map.vertices[t[2]] - a;
    const Eigen::Vector3d p = ray.direction.cross(e2);
    const double det = e1.dot(p);
    constexpr double kParallel = 1e-12;  // ray in the triangle's plane
    if (std::abs(det) < kParallel) continue;
    const Eigen::Vector3d s = ray.origin - a;
    const double u = s.dot(p) / det;
    if (u < 0 || u > 1) continue;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = ray.direction.dot(q) / det;
    if (v < 0 || u + v > 1) continue;
    const double d = e2.dot(q) / det;
    if (d > 1e-9 && d < best) best = d;
  }
  return best;
}

double luminance(const Eigen::Vector3f& rgb) { return 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]; }
double luminance(const cv::Vec3f& bgr) { return 0.0722 * bgr[0] + 0.7152 * bgr[1] + 0.2126 * bgr[2]; }

// Mean relative error of the irradiance on the table (z = 0, facing up) at a few points:
// the map (mesh hit → its texture, a miss → the distant environment) against the room.
double table_irradiance_rel(const RadianceMap& map, const SyntheticRoom& room) {
  const std::vector<Eigen::Vector3d> points = {{0, 0, 0}, {0.3, 0.2, 0}, {-0.3, -0.2, 0}, {0.2, -0.3, 0}};
  double sum_rel = 0;
  for (const auto& p : points) {
    double e_map = 0, e_true = 0;
    const int n = kIrradianceSamplesPerSide;
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) {
        // Cosine-weighted (Malley): a uniform disc sample lifted to the hemisphere.
        const double u1 = (i + 0.5) / n, u2 = (j + 0.5) / n;
        const double r = std::sqrt(u1), phi = 2 * std::numbers::pi * u2;
        const Eigen::Vector3d d(r * std::cos(phi), r * std::sin(phi), std::sqrt(std::max(0.0, 1 - u1)));
        const Ray ray{p, d};
        e_true += luminance(room.radiance_at(ray.at(room.hit_distance(ray))));
        const double t = mesh_hit(map, ray);
        const auto l = std::isfinite(t) ? map.radiance_at(ray.at(t)) : map.environment_radiance(d);
        if (l) e_map += luminance(*l);
      }
    }
    sum_rel += e_true > 0 ? std::abs(e_map - e_true) / e_true : 0;
  }
  return sum_rel / static_cast<double>(points.size());
}

// Worst relative error of the room's width, depth and ceiling height above C1, each wall
// placed at the median coordinate of the stereo vertices nearest to it in truth.
double room_size_rel(const RadianceMap& map, const SyntheticRoom& room, const Eigen::Vector3d& c1) {
  std::array<std::vector<double>, 6> coord;  // -x, +x, -y, +y, (floor), ceiling
  for (std::size_t t = 0; t < map.triangles.size(); ++t) {
    if (map.triangle_source[t] != TriangleSource::kStereo) continue;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& v = map.vertices[map.triangles[t][k]];
      int face = 0;
      double best = std::numeric_limits<double>::infinity();
      for (int a = 0; a < 3; ++a) {
        for (int side = 0; side < 2; ++side) {
          const double d = std::abs(v[a] - (side ? room.max_m[a] : room.min_m[a]));
          if (d < best) best = d, face = 2 * a + side;
        }
      }
      coord[face].push_back(v[face / 2]);
    }
  }
  auto median = [](std::vector<double> v) {
    if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  double worst = 0;
  for (int a = 0; a < 2; ++a) {
    const double size = median(coord[2 * a + 1]) - median(coord[2 * a]);
    const double truth = room.max_m[a] - room.min_m[a];
    worst = std::max(worst, std::isfinite(size) ? std::abs(size - truth) / truth : 1.0);
  }
  const double height = median(coord[5]) - c1.z();
  const double truth_h = room.max_m.z() - c1.z();
  return std::max(worst, std::isfinite(height) ? std::abs(height - truth_h) / truth_h : 1.0);
}

}  // namespace

Report run_map_bench(const Options& options) {
  if (!options.scene_file.empty()) {
    throw Error(ErrorCode::kUnsupported,
                options.scene_file + ": sim scenes are not available to this benchmark yet; it runs on the synthetic room");
  }
  Report report("map");
  report.set_plot_error("lamp_corner_rel");
  const SyntheticRoom room;
  const LensFalloff falloff = LensFalloff::sato1999();
  const std::vector<int> sizes = options.quick ? std::vector<int>{512, 1024} : std::vector<int>{512, 1024, 1536};
  const std::vector<int> counts = options.quick ? std::vector<int>{800} : std::vector<int>{100, 400, 800, 2000};
  const int repeats = options.repeats > 0 ? options.repeats : (options.quick ? 2 : 5);
  constexpr double kNoise = 0.005;  // relative, per pixel: a well-exposed merged bracket
  for (int size : sizes) {
    SyntheticRoom r = room;
    r.supersample = size > 768 ? 2 : 3;
    const FisheyeCamera cam1(FisheyeIntrinsics::equidistant(size, size, 185), CameraPose::from_config({-0.25, 0.3, 0.05}, {0, 0, 0}));
    const FisheyeCamera cam2(FisheyeIntrinsics::equidistant(size, size, 185), CameraPose::from_config({0.25, 0.3, 0.05}, {0, 0, 0}));
    const FisheyeCapture c1{r.render(cam1, falloff, kNoise, 1), cam1};
    const FisheyeCapture c2{r.render(cam2, falloff, kNoise, 2), cam2};
    const Truth truth{r};
    for (int count : counts) {
      MapOptions mo;
      mo.feature_count = count;
      RadianceMap map;
      MapBuildTrace trace;
      std::vector<std::vector<std::pair<std::string, double>>> stage_runs;
      const Timing timing = time_runs(repeats, [&] {
        map = build_radiance_map(c1, c2, mo, falloff, &trace);
        stage_runs.push_back(map.stats.stage_ms);
      });
      // Matches against the truth.
      int correct = 0;
      for (const auto& m : trace.matches) {
        const Eigen::Vector3d p1 = truth.hit(cam1, trace.features1[m.feature1].pixel);
        const Eigen::Vector3d p2 = truth.hit(cam2, trace.features2[m.feature2].pixel);
        correct += (p1 - p2).norm() < kSamePointRel * (p1 - cam1.pose().position_m).norm();
      }
      std::vector<Eigen::Vector3d> hits2;
      for (const auto& f : trace.features2) hits2.push_back(truth.hit(cam2, f.pixel));
      int matchable = 0;
      for (const auto& f : trace.features1) {
        const Eigen::Vector3d p1 = truth.hit(cam1, f.pixel);
        const double tol = kSamePointRel * (p1 - cam1.pose().position_m).norm();
        matchable += std::any_of(hits2.begin(), hits2.end(), [&](const Eigen::Vector3d& p2) { return (p1 - p2).norm() < tol; });
      }
      double lamp = 0;
      for (const auto& corner : r.lamp_corners()) {
        double best = std::numeric_limits<double>::infinity();
        for (const auto& v : map.vertices) best = std::min(best, (v - corner).norm());
        lamp = std::max(lamp, best / (corner - cam1.pose().position_m).norm());
      }
      const nlohmann::json params = {{"image_px", size}, {"feature_count", count}, {"scene", "synthetic_room"}};
      const auto& s = map.stats;
      report.add({"omnilux", params, timing.median_ms,
                  {{"match_precision", trace.matches.empty() ? 0.0 : double(correct) / double(trace.matches.size())},
                   {"match_recall", matchable > 0 ? double(correct) / matchable : 0.0},
                   {"lamp_corner_rel", lamp},
                   {"room_size_rel", room_size_rel(map, r, cam1.pose().position_m)},
                   {"table_irradiance_rel", table_irradiance_rel(map, r)},
                   {"points", s.points},
                   {"features_fev1", s.features_fev1},
                   {"mean_confidence", s.mean_confidence}}});
      // Per stage: the median over the timed runs (the warm-up run is the first entry).
      for (std::size_t k = 0; k < s.stage_ms.size(); ++k) {
        std::vector<double> t;
        for (std::size_t run = 1; run < stage_runs.size(); ++run) t.push_back(stage_runs[run][k].second);
        std::nth_element(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(t.size() / 2), t.end());
        report.add({"omnilux/" + s.stage_ms[k].first, params, t[t.size() / 2], nlohmann::json::object()});
      }
    }
  }
  return report;
}

}  // namespace omnilux::bench
