// `omnilux bench map`: the radiance-map build, timed per stage, with its accuracy against
// the truth of a synthetic room (checkered walls, a ceiling lamp) or, with --scene, of a
// simulated scene (its fisheye's ideal merged HDR captures at C1 and C2): match precision
// and recall, lamp-corner error, room-size error and the irradiance on the table.
//
// "omnilux" rebuilds with one RadianceMapBuilder (the lens tables kept, as the daemon
// does); its peer "omnilux/uncached" is build_radiance_map, which computes them per build.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "bench/stages.h"
#include "config/scene_loader.h"
#include "core/error.h"
#include "pipeline/map_builder.h"
#include "pipeline/map_synthetic.h"
#include "sim/sim_rig.h"

namespace omnilux::bench {
namespace {

// Two rays see the same surface point when their true hits are this close, relative to
// the range: well above the subpixel localisation error, well below a checker cell.
constexpr double kSamePointRel = 0.01;
// Cosine-weighted directions per table point for the irradiance (a stratified grid).
constexpr int kIrradianceSamplesPerSide = 48;
constexpr double kNoise = 0.005;  // relative, per pixel: a well-exposed merged bracket
// Truth rays leave the table top this far above it, so that they do not hit it.
constexpr double kTableOffsetM = 1e-4;
// Table points of the irradiance error, offsets from the table's centre (metres).
const std::vector<Eigen::Vector3d> kTableOffsets = {{0, 0, 0}, {0.3, 0.2, 0}, {-0.3, -0.2, 0}, {0.2, -0.3, 0}};

double luminance(const Eigen::Vector3f& rgb) { return 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]; }
double luminance(const cv::Vec3f& bgr) { return 0.0722 * bgr[0] + 0.7152 * bgr[1] + 0.2126 * bgr[2]; }

// What a map is built from at one image size, and the truth it is measured against.
struct BenchCase {
  std::string scene;
  std::optional<FisheyeCapture> c1, c2;
  std::function<Eigen::Vector3d(const Ray&)> hit;    // the true surface point along a ray (NaN: none)
  std::function<double(const Ray&)> luminance;       // the true luminance arriving along a ray
  std::vector<Eigen::Vector3d> lamp_corners;         // those both cameras see within θ_max
  Eigen::Vector3d room_min, room_max;                // the room's box (floor corner, ceiling corner)
  std::vector<Eigen::Vector3d> table_points;         // on the table top, facing up
};

BenchCase synthetic_case(const SyntheticRoom& room, int size, const LensFalloff& falloff) {
  auto r = std::make_shared<SyntheticRoom>(room);
  r->supersample = size > 768 ? 2 : 3;
  const FisheyeCamera cam1(FisheyeIntrinsics::equidistant(size, size, 185), CameraPose::from_config({-0.25, 0.3, 0.05}, {0, 0, 0}));
  const FisheyeCamera cam2(FisheyeIntrinsics::equidistant(size, size, 185), CameraPose::from_config({0.25, 0.3, 0.05}, {0, 0, 0}));
  BenchCase c;
  c.scene = "synthetic_room";
  c.c1 = FisheyeCapture{r->render(cam1, falloff, kNoise, 1), cam1};
  c.c2 = FisheyeCapture{r->render(cam2, falloff, kNoise, 2), cam2};
  c.hit = [r](const Ray& ray) { return ray.at(r->hit_distance(ray)); };
  c.luminance = [r](const Ray& ray) { return luminance(r->radiance_at(ray.at(r->hit_distance(ray)))); };
  c.lamp_corners = r->lamp_corners();
  c.room_min = r->min_m;
  c.room_max = r->max_m;
  for (const auto& o : kTableOffsets) c.table_points.push_back(o);
  return c;
}

// The fisheye's ideal merged HDR image at `tag`: the radiance through the lens's
// response (falloff and vignetting), with seeded relative noise.
cv::Mat sim_capture(const SimRig& rig, const std::string& tag, std::uint64_t seed) {
  cv::Mat factor;
  cv::cvtColor(rig.fisheye_factor(tag), factor, cv::COLOR_GRAY2BGR);
  cv::Mat noise(factor.size(), CV_32FC3);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(1.0), cv::Scalar::all(kNoise));
  const cv::Mat image = rig.fisheye_radiance(tag).mul(factor).mul(noise);
  return cv::max(image, 0.0);
}

// The scene with its fisheye at `size` × `size` pixels (the same field of view).
BenchCase sim_case(const SceneOptions& options, int size, double theta_max_rad) {
  SceneOptions sized = options;
  sized.fisheye.width = size;
  sized.fisheye.height = size;
  auto rig = std::make_shared<const SimRig>(sized);
  const std::shared_ptr<const SimScene> scene(rig, &rig->scene());
  const FisheyeCamera& cam1 = rig->fisheye_camera("C1");
  const FisheyeCamera& cam2 = rig->fisheye_camera("C2");
  BenchCase c;
  c.scene = options.name;
  c.c1 = FisheyeCapture{sim_capture(*rig, "C1", 1), cam1};
  c.c2 = FisheyeCapture{sim_capture(*rig, "C2", 2), cam2};
  c.hit = [scene](const Ray& ray) {
    const RayHit h = scene->geometry().intersect(TraceRay::from(ray));
    return h.hit() ? ray.at(h.t) : Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  };
  c.luminance = [scene](const Ray& ray) {
    return luminance(scene->trace(TraceRay::from(ray, kTableOffsetM), false));
  };
  const auto seen = [&](const FisheyeCamera& cam, const Eigen::Vector3d& p) {
    const auto px = cam.project_world(p);
    const auto theta = px ? cam.theta_of_pixel(*px) : std::nullopt;
    return theta && *theta <= theta_max_rad;
  };
  for (const EmitterTruth& e : scene->emitters()) {
    if (e.kind != "lamp") continue;
    for (const auto& corner : e.corners) {
      if (seen(cam1, corner) && seen(cam2, corner)) c.lamp_corners.push_back(corner);
    }
  }
  const RoomOptions& room = scene->options().room;
  c.room_min = Eigen::Vector3d(room.min_m[0], room.min_m[1], room.min_m[2]);
  c.room_max = c.room_min + Eigen::Vector3d(room.size_m[0], room.size_m[1], room.size_m[2]);
  const TableOptions& table = scene->options().table;
  for (const auto& o : kTableOffsets) c.table_points.push_back(Eigen::Vector3d(table.center_m[0], table.center_m[1], 0) + o);
  return c;
}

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

// Mean relative error of the irradiance on the table (facing up) at a few points: the
// map (mesh hit → its texture, a miss → the distant environment) against the truth.
double table_irradiance_rel(const RadianceMap& map, const BenchCase& truth) {
  double sum_rel = 0;
  for (const auto& p : truth.table_points) {
    double e_map = 0, e_true = 0;
    const int n = kIrradianceSamplesPerSide;
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) {
        // Cosine-weighted (Malley): a uniform disc sample lifted to the hemisphere.
        const double u1 = (i + 0.5) / n, u2 = (j + 0.5) / n;
        const double r = std::sqrt(u1), phi = 2 * std::numbers::pi * u2;
        const Eigen::Vector3d d(r * std::cos(phi), r * std::sin(phi), std::sqrt(std::max(0.0, 1 - u1)));
        const Ray ray{p, d};
        e_true += truth.luminance(ray);
        const double t = mesh_hit(map, ray);
        const auto l = std::isfinite(t) ? map.radiance_at(ray.at(t)) : map.environment_radiance(d);
        if (l) e_map += luminance(*l);
      }
    }
    sum_rel += e_true > 0 ? std::abs(e_map - e_true) / e_true : 0;
  }
  return sum_rel / static_cast<double>(truth.table_points.size());
}

// Worst relative error of the room's width, depth and ceiling height above C1, each wall
// placed at the median coordinate of the stereo vertices nearest to it in truth.
double room_size_rel(const RadianceMap& map, const BenchCase& truth, const Eigen::Vector3d& c1) {
  std::array<std::vector<double>, 6> coord;  // -x, +x, -y, +y, (floor), ceiling
  for (std::size_t t = 0; t < map.triangles.size(); ++t) {
    if (map.triangle_source[t] != TriangleSource::kStereo) continue;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& v = map.vertices[map.triangles[t][k]];
      int face = 0;
      double best = std::numeric_limits<double>::infinity();
      for (int a = 0; a < 3; ++a) {
        for (int side = 0; side < 2; ++side) {
          const double d = std::abs(v[a] - (side ? truth.room_max[a] : truth.room_min[a]));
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
    const double true_size = truth.room_max[a] - truth.room_min[a];
    worst = std::max(worst, std::isfinite(size) ? std::abs(size - true_size) / true_size : 1.0);
  }
  const double height = median(coord[5]) - c1.z();
  const double truth_h = truth.room_max.z() - c1.z();
  return std::max(worst, std::isfinite(height) ? std::abs(height - truth_h) / truth_h : 1.0);
}

// The accuracy figures of one map against its case's truth.
nlohmann::json accuracy(const RadianceMap& map, const MapBuildTrace& trace, const BenchCase& truth) {
  const FisheyeCamera& cam1 = truth.c1->camera;
  const FisheyeCamera& cam2 = truth.c2->camera;
  const Eigen::Vector3d c1 = cam1.pose().position_m;
  const auto hit = [&](const FisheyeCamera& cam, const Eigen::Vector2d& px) {
    const auto r = cam.ray(px);
    return r ? truth.hit(*r) : Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  };
  int correct = 0;
  for (const auto& m : trace.matches) {
    const Eigen::Vector3d p1 = hit(cam1, trace.features1[m.feature1].pixel);
    const Eigen::Vector3d p2 = hit(cam2, trace.features2[m.feature2].pixel);
    correct += (p1 - p2).norm() < kSamePointRel * (p1 - c1).norm();
  }
  std::vector<Eigen::Vector3d> hits2;
  for (const auto& f : trace.features2) hits2.push_back(hit(cam2, f.pixel));
  int matchable = 0;
  for (const auto& f : trace.features1) {
    const Eigen::Vector3d p1 = hit(cam1, f.pixel);
    const double tol = kSamePointRel * (p1 - c1).norm();
    matchable += std::any_of(hits2.begin(), hits2.end(), [&](const Eigen::Vector3d& p2) { return (p1 - p2).norm() < tol; });
  }
  // Each lamp corner against the nearest vertex, relative to its distance from C1.
  std::vector<double> lamp;
  for (const auto& corner : truth.lamp_corners) {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& v : map.vertices) best = std::min(best, (v - corner).norm());
    lamp.push_back(best / (corner - c1).norm());
  }
  std::sort(lamp.begin(), lamp.end());
  // Where the error comes from: each corner's image against the nearest blob corner found
  // (localisation, pixels), and whether a match of that feature made it into the map.
  double corner_px = 0;
  int corners_matched = 0;
  for (const auto& corner : truth.lamp_corners) {
    for (int k = 0; k < 2; ++k) {
      const FisheyeCamera& cam = k == 0 ? cam1 : cam2;
      const auto& features = k == 0 ? trace.features1 : trace.features2;
      const auto px = cam.project_world(corner);
      if (!px) continue;
      double best = std::numeric_limits<double>::infinity();
      int best_i = -1;
      for (std::size_t i = 0; i < features.size(); ++i) {
        if (features[i].kind != FeatureKind::kBlobCorner) continue;
        const double d = (features[i].pixel - *px).norm();
        if (d < best) best = d, best_i = static_cast<int>(i);
      }
      corner_px = std::max(corner_px, best);
      if (k == 0 && best_i >= 0) {
        corners_matched += std::any_of(trace.matches.begin(), trace.matches.end(),
                                       [&](const StereoPoint& m) { return m.feature1 == best_i; });
      }
    }
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const auto& s = map.stats;
  return {{"match_precision", trace.matches.empty() ? 0.0 : double(correct) / double(trace.matches.size())},
          {"match_recall", matchable > 0 ? double(correct) / matchable : 0.0},
          {"lamp_corner_rel", lamp.empty() ? nan : lamp.back()},
          {"lamp_corner_rel_median", lamp.empty() ? nan : lamp[lamp.size() / 2]},
          {"lamp_corners", lamp.size()},
          {"lamp_corner_px", truth.lamp_corners.empty() ? nan : corner_px},
          {"lamp_corners_matched", corners_matched},
          {"room_size_rel", room_size_rel(map, truth, c1)},
          {"table_irradiance_rel", table_irradiance_rel(map, truth)},
          {"points", s.points},
          {"features_fev1", s.features_fev1},
          {"mean_confidence", s.mean_confidence}};
}

// Per stage: the median over the timed runs (the warm-up run is the first entry).
void add_stage_rows(Report& report, const std::string& method, const nlohmann::json& params,
                    const std::vector<std::vector<std::pair<std::string, double>>>& stage_runs) {
  for (std::size_t k = 0; k < stage_runs.front().size(); ++k) {
    std::vector<double> t;
    for (std::size_t run = 1; run < stage_runs.size(); ++run) t.push_back(stage_runs[run][k].second);
    std::nth_element(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(t.size() / 2), t.end());
    report.add({method + "/" + stage_runs.front()[k].first, params, t[t.size() / 2], nlohmann::json::object()});
  }
}

}  // namespace

Report run_map_bench(const Options& options) {
  Report report("map");
  report.set_plot_error("lamp_corner_rel");
  const LensFalloff falloff = LensFalloff::sato1999();
  const double theta_max = MapOptions{}.theta_max_deg * std::numbers::pi / 180.0;
  std::optional<SceneOptions> scene;
  if (!options.scene_file.empty()) scene = load_scene(options.scene_file).value();
  const std::vector<int> sizes = options.quick ? std::vector<int>{512, 1024} : std::vector<int>{512, 1024, 1536};
  const std::vector<int> counts = options.quick ? std::vector<int>{800} : std::vector<int>{100, 400, 800, 2000};
  const int repeats = options.repeats > 0 ? options.repeats : (options.quick ? 2 : 5);
  for (int size : sizes) {
    const BenchCase truth = scene ? sim_case(*scene, size, theta_max) : synthetic_case(SyntheticRoom{}, size, falloff);
    RadianceMapBuilder builder(falloff);
    for (int count : counts) {
      MapOptions mo;
      mo.feature_count = count;
      const nlohmann::json params = {{"image_px", size}, {"feature_count", count}, {"scene", truth.scene}};
      RadianceMap map;
      MapBuildTrace trace;
      std::vector<std::vector<std::pair<std::string, double>>> stage_runs;
      const Timing timing = time_runs(repeats, [&] {
        map = builder.build(*truth.c1, *truth.c2, mo, &trace);
        stage_runs.push_back(map.stats.stage_ms);
      });
      report.add({"omnilux", params, timing.median_ms, accuracy(map, trace, truth)});
      add_stage_rows(report, "omnilux", params, stage_runs);

      RadianceMap uncached;
      std::vector<std::vector<std::pair<std::string, double>>> uncached_runs;
      const Timing uncached_timing = time_runs(repeats, [&] {
        uncached = build_radiance_map(*truth.c1, *truth.c2, mo, falloff);
        uncached_runs.push_back(uncached.stats.stage_ms);
      });
      report.add({"omnilux/uncached", params, uncached_timing.median_ms, nlohmann::json::object()});
      add_stage_rows(report, "omnilux/uncached", params, uncached_runs);
    }
  }
  return report;
}

}  // namespace omnilux::bench
