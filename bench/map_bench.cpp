// `omnilux bench map`: the radiance-map build, timed per stage, with its accuracy against
// the truth of a synthetic room (checkered walls, a ceiling lamp; HDR images rendered
// directly) or, with --scene, of a simulated scene: match precision and recall,
// lamp-corner error, room-size error and the irradiance on the table.
//
// On a scene, "omnilux" is the daemon's rebuild from the fisheye's two shutter brackets
// (8-bit frames through the simulated sensor): both merged with the response recovered
// once, then the map; its first stage is the merge. "omnilux/ideal-hdr" builds from
// the scene's ideal merged HDR images instead (the true radiance through the lens, with
// 0.5 % noise): the map's own error, without the merge's. The merged radiance is in
// the response's units: it is put in the scene's by one factor, the median ratio of
// the ideal to the merged image over FEV1's valid pixels (the fisheye's photometric
// calibration, which a lab does once).
//
// The table irradiance of the map and of the truth are the same converged sum
// (render/reference_irradiance.h) over the map's radiance field (as the renderer sees
// it) and over the scene's, so that a thin lamp's few directions do not alias.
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
#include <span>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "bench/bracket_map.h"
#include "bench/stages.h"
#include "config/scene_loader.h"
#include "core/error.h"
#include "pipeline/map_builder.h"
#include "pipeline/map_synthetic.h"
#include "render/light_integrator.h"
#include "render/map_radiance_field.h"
#include "render/reference_irradiance.h"
#include "sim/sim_radiance_field.h"
#include "sim/sim_rig.h"

namespace omnilux::bench {
namespace {

// Two rays see the same surface point when their true hits are this close, relative to
// the range: well above the subpixel localisation error, well below a checker cell.
constexpr double kSamePointRel = 0.01;
constexpr double kNoise = 0.005;
// A lamp corner is seen from a camera when a ray aimed just inside it (kCornerInsetM)
// ends this close to its aim.
constexpr double kCornerVisibleM = 0.01;
constexpr double kCornerInsetM = 0.001;  // relative, per pixel: a well-exposed merged bracket
// Table points of the irradiance error: a grid of offsets from the table's centre
// (metres), inside the lab's 1.6 × 0.9 m top.
const std::vector<double> kTableOffsetsX = {-0.5, 0.0, 0.5};
const std::vector<double> kTableOffsetsY = {-0.3, 0.0, 0.3};
// A table point with something this close straight above it is under a real object on
// the table (a box, a book), which the fisheye looking up cannot see: not used.
constexpr double kTableClearanceM = 0.5;

double luminance(const Eigen::Vector3d& rgb) { return 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]; }

// The synthetic room as a radiance field: its analytic hit and radiance.
class SyntheticRoomField : public RadianceField {
 public:
  explicit SyntheticRoomField(std::shared_ptr<const SyntheticRoom> room) : room_(std::move(room)) {}

  void intersect(std::span<const Ray> rays, std::span<FieldHit> hits) const override {
    for (std::size_t i = 0; i < rays.size(); ++i) {
      const double t = room_->hit_distance(rays[i]);
      FieldHit& h = hits[i];
      h = FieldHit{};
      h.direction = rays[i].direction.cast<float>();
      if (!std::isfinite(t)) {
        h.point = (rays[i].origin + rays[i].direction).cast<float>();
        continue;
      }
      h.distance = static_cast<float>(t);
      h.point = rays[i].at(t).cast<float>();
      h.primitive = 0;
    }
  }
  void radiance(std::span<const FieldHit> hits, std::span<Eigen::Vector3f> radiance) const override {
    for (std::size_t i = 0; i < hits.size(); ++i) {
      if (hits[i].distant()) {
        radiance[i].setZero();
        continue;
      }
      // The hit is in float; the room tells its faces apart to 1e-9 m: snap it back onto
      // the nearest face.
      Eigen::Vector3d p = hits[i].point.cast<double>();
      int axis = 0;
      double face = 0, best = std::numeric_limits<double>::infinity();
      for (int a = 0; a < 3; ++a) {
        for (double f : {room_->min_m[a], room_->max_m[a]}) {
          if (std::abs(p[a] - f) < best) best = std::abs(p[a] - f), axis = a, face = f;
        }
      }
      p[axis] = face;
      const cv::Vec3f bgr = room_->radiance_at(p);
      radiance[i] = Eigen::Vector3f(bgr[2], bgr[1], bgr[0]);
    }
  }

 private:
  std::shared_ptr<const SyntheticRoom> room_;
};

// A field that keeps alive what it refers to.
template <class Field, class Owner>
class OwningField : public Field {
 public:
  OwningField(std::shared_ptr<const Owner> owner, const Owner& referred) : Field(referred), owner_(std::move(owner)) {}

 private:
  std::shared_ptr<const Owner> owner_;
};

// What a map is built from at one image size, and the truth it is measured against.
struct BenchCase {
  std::string scene;
  std::optional<FisheyeCapture> c1, c2;
  std::function<Eigen::Vector3d(const Ray&)> hit;    // the true surface point along a ray (NaN: none)
  std::shared_ptr<const RadianceField> field;        // the true light
  std::vector<Eigen::Vector3d> lamp_corners;         // those both cameras see, within θ_max
  Eigen::Vector3d room_min, room_max;                // the room's box (floor corner, ceiling corner)
  std::vector<Eigen::Vector3d> table_points;         // on the table top, facing up, nothing right above
  std::vector<double> table_luminance;               // the true irradiance there (luminance)
  // A scene's: the fisheye's brackets at C1 and C2, their merger, and the factor from
  // the merged radiance to the scene's units.
  std::vector<BracketFrame> bracket1, bracket2;
  std::shared_ptr<const BracketMerger> merger;
  double merged_scale = 1;
};

// The table points of the grid about `centre` that have nothing close above, and the
// truth's irradiance at each.
void add_table_points(BenchCase& c, const Eigen::Vector3d& centre) {
  for (double x : kTableOffsetsX) {
    for (double y : kTableOffsetsY) {
      const Eigen::Vector3d p = centre + Eigen::Vector3d(x, y, 0);
      const Eigen::Vector3d above = c.hit(Ray{p + kRayOffsetM * Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ()});
      if (above.allFinite() && above.z() - p.z() < kTableClearanceM) continue;
      const double e = luminance(reference_irradiance(*c.field, p, Eigen::Vector3d::UnitZ()));
      if (!(e > 0)) continue;  // no light to be relative to
      c.table_points.push_back(p);
      c.table_luminance.push_back(e);
    }
  }
}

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
  c.field = std::make_shared<SyntheticRoomField>(r);
  c.lamp_corners = r->lamp_corners();
  c.room_min = r->min_m;
  c.room_max = r->max_m;
  add_table_points(c, Eigen::Vector3d::Zero());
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

// The median ratio of `ideal` to `merged` (green) over the pixels within θ_max where
// both are positive.
double merged_scale(const cv::Mat& merged, const cv::Mat& ideal, const FisheyeCamera& camera, double theta_max_rad) {
  std::vector<double> ratio;
  for (int y = 0; y < merged.rows; ++y) {
    for (int x = 0; x < merged.cols; ++x) {
      const auto theta = camera.theta_of_pixel(Eigen::Vector2d(x, y));
      if (!theta || *theta > theta_max_rad) continue;
      const float m = merged.at<cv::Vec3f>(y, x)[1], i = ideal.at<cv::Vec3f>(y, x)[1];
      if (m > 0 && i > 0) ratio.push_back(i / m);
    }
  }
  if (ratio.empty()) throw Error(ErrorCode::kInvalidInput, "bench map: the merged FEV1 has no valid pixel");
  std::nth_element(ratio.begin(), ratio.begin() + static_cast<std::ptrdiff_t>(ratio.size() / 2), ratio.end());
  return ratio[ratio.size() / 2];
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
  c.field = std::make_shared<OwningField<SimRadianceField, SimScene>>(scene, *scene);
  const FisheyeSimOptions& f = rig->options().fisheye;
  for (std::size_t k = 0; k < f.exposures_us.size(); ++k) {
    for (auto [tag, bracket] : {std::pair{"C1", &c.bracket1}, std::pair{"C2", &c.bracket2}}) {
      bracket->push_back({rig->fisheye_frame(tag, k, {f.exposures_us[k], f.gain}, PixelFormat::kBgr8),
                          f.exposures_us[k], std::string(tag) + "/" + std::to_string(k)});
    }
  }
  c.merger = std::make_shared<const BracketMerger>(c.bracket1);
  c.merged_scale = merged_scale(c.merger->merge(c.bracket1).radiance, c.c1->hdr, cam1, theta_max_rad);
  // Within θ_max and not hidden (the box on the lab's table hides part of the ceiling
  // from C2, 5 cm below its top).
  const auto seen = [&](const FisheyeCamera& cam, const Eigen::Vector3d& p) {
    const auto px = cam.project_world(p);
    const auto theta = px ? cam.theta_of_pixel(*px) : std::nullopt;
    if (!theta || *theta > theta_max_rad) return false;
    const Eigen::Vector3d from = cam.pose().position_m;
    const Eigen::Vector3d hit = c.hit(Ray{from, (p - from).normalized()});
    return hit.allFinite() && (hit - p).norm() < kCornerVisibleM;
  };
  // Aimed a millimetre inside the lamp: a ray at the corner itself grazes the edge.
  const auto inside = [](const EmitterTruth& e, const Eigen::Vector3d& corner) {
    const Eigen::Vector3d centre = (e.corners[0] + e.corners[1] + e.corners[2] + e.corners[3]) / 4;
    return Eigen::Vector3d(corner + kCornerInsetM * (centre - corner).normalized());
  };
  for (const EmitterTruth& e : scene->emitters()) {
    if (e.kind != "lamp") continue;
    for (const auto& corner : e.corners) {
      if (seen(cam1, inside(e, corner)) && seen(cam2, inside(e, corner))) c.lamp_corners.push_back(corner);
    }
  }
  const RoomOptions& room = scene->options().room;
  c.room_min = Eigen::Vector3d(room.min_m[0], room.min_m[1], room.min_m[2]);
  c.room_max = c.room_min + Eigen::Vector3d(room.size_m[0], room.size_m[1], room.size_m[2]);
  const TableOptions& table = scene->options().table;
  add_table_points(c, Eigen::Vector3d(table.center_m[0], table.center_m[1], 0));
  return c;
}

// Mean relative error of the irradiance on the table (facing up): the map's field (as
// the renderer traces it, its radiance times `scale`) against the truth's, the same
// converged sum.
double table_irradiance_rel(const RadianceMap& map, const BenchCase& truth, double scale) {
  const MapRadianceField field(map);
  double sum_rel = 0;
  for (std::size_t i = 0; i < truth.table_points.size(); ++i) {
    const double e_map = scale * luminance(reference_irradiance(field, truth.table_points[i], Eigen::Vector3d::UnitZ()));
    sum_rel += std::abs(e_map - truth.table_luminance[i]) / truth.table_luminance[i];
  }
  return truth.table_points.empty() ? std::numeric_limits<double>::quiet_NaN()
                                    : sum_rel / static_cast<double>(truth.table_points.size());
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
nlohmann::json accuracy(const RadianceMap& map, const MapBuildTrace& trace, const BenchCase& truth, double scale) {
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
          {"table_irradiance_rel", table_irradiance_rel(map, truth, scale)},
          {"table_points", truth.table_points.size()},
          {"points", s.points},
          {"features_fev1", s.features_fev1},
          {"mean_confidence", s.mean_confidence},
          {"clipped_fraction", s.clipped_fraction_fev1},
          {"blobs_untriangulated", s.bright_blobs_untriangulated},
          {"falloff_slope", s.falloff_slope},
          {"falloff_slope_sigma", s.falloff_slope_sigma},
          {"warnings", s.warnings.size()}};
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
      mo.ground_height_m = truth.room_min.z();  // the floor, as the daemon's config gives it
      const nlohmann::json params = {{"image_px", size}, {"feature_count", count}, {"scene", truth.scene}};
      using StageRuns = std::vector<std::vector<std::pair<std::string, double>>>;
      // The captures "omnilux" builds from: merged from the brackets each run, or the ideal.
      FisheyeCapture fev1 = *truth.c1, fev2 = *truth.c2;
      // Starts a run's stage times with the merge's.
      const auto merge = [&](StageRuns& runs) {
        runs.emplace_back();
        if (!truth.merger) return;
        const auto start = std::chrono::steady_clock::now();
        BracketMerger::Merged m1 = truth.merger->merge(truth.bracket1), m2 = truth.merger->merge(truth.bracket2);
        fev1.hdr = std::move(m1.radiance), fev1.flags = std::move(m1.flags);
        fev2.hdr = std::move(m2.radiance), fev2.flags = std::move(m2.flags);
        runs.back().emplace_back("merge", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
      };
      const auto add_stages = [](StageRuns& runs, const RadianceMap& built) {
        runs.back().insert(runs.back().end(), built.stats.stage_ms.begin(), built.stats.stage_ms.end());
      };

      RadianceMap map;
      MapBuildTrace trace;
      StageRuns stage_runs;
      const Timing timing = time_runs(repeats, [&] {
        merge(stage_runs);
        map = builder.build(fev1, fev2, mo, &trace);
        add_stages(stage_runs, map);
      });
      report.add({"omnilux", params, timing.median_ms, accuracy(map, trace, truth, truth.merger ? truth.merged_scale : 1)});
      add_stage_rows(report, "omnilux", params, stage_runs);

      if (truth.merger) {
        RadianceMap ideal;
        MapBuildTrace ideal_trace;
        const Timing ideal_timing = time_runs(repeats, [&] { ideal = builder.build(*truth.c1, *truth.c2, mo, &ideal_trace); });
        report.add({"omnilux/ideal-hdr", params, ideal_timing.median_ms, accuracy(ideal, ideal_trace, truth, 1)});
      }

      RadianceMap uncached;
      StageRuns uncached_runs;
      const Timing uncached_timing = time_runs(repeats, [&] {
        merge(uncached_runs);
        uncached = build_radiance_map(fev1, fev2, mo, falloff);
        add_stages(uncached_runs, uncached);
      });
      report.add({"omnilux/uncached", params, uncached_timing.median_ms, nlohmann::json::object()});
      add_stage_rows(report, "omnilux/uncached", params, uncached_runs);
    }
  }
  return report;
}

}  // namespace omnilux::bench
