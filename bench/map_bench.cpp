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
#include "bench/map_accuracy.h"
#include "bench/stages.h"
#include "core/error.h"
#include "pipeline/map/map_builder.h"
#include "sim/scene_loader.h"
#include "sim/sim_bracket.h"
#include "sim/sim_rig.h"
#include "sim/synthetic/map_synthetic.h"

namespace omnilux::bench {
namespace {

// Two rays see the same surface point when their true hits are this close, relative to
// the range: well above the subpixel localisation error, well below a checker cell.
constexpr double kSamePointRel = 0.01;
constexpr double kNoise = 0.005;  // relative, per pixel: a well-exposed merged bracket

// What a map is built from at one image size, and the truth it is measured against.
struct BenchCase {
  MapTruth truth;
  std::optional<FisheyeCapture> c1, c2;
  // A scene's: the fisheye's brackets at C1 and C2, their merger, and the factor from
  // the merged radiance to the scene's units.
  std::vector<BracketFrame> bracket1, bracket2;
  std::shared_ptr<const BracketMerger> merger;
  double merged_scale = 1;
};

BenchCase synthetic_case(const SyntheticRoom& room, int size, const LensFalloff& falloff) {
  auto r = std::make_shared<SyntheticRoom>(room);
  r->supersample = size > 768 ? 2 : 3;
  const FisheyeCamera cam1(FisheyeIntrinsics::equidistant(size, size, 185), CameraPose::from_config({-0.25, 0.3, 0.05}, {0, 0, 0}));
  const FisheyeCamera cam2(FisheyeIntrinsics::equidistant(size, size, 185), CameraPose::from_config({0.25, 0.3, 0.05}, {0, 0, 0}));
  BenchCase c;
  c.c1 = FisheyeCapture{r->render(cam1, falloff, kNoise, 1), cam1};
  c.c2 = FisheyeCapture{r->render(cam2, falloff, kNoise, 2), cam2};
  c.truth = synthetic_map_truth(r);
  return c;
}

// The fisheye's ideal merged HDR image at `tag`, with seeded relative noise.
cv::Mat sim_capture(const SimRig& rig, const std::string& tag, std::uint64_t seed) {
  const cv::Mat ideal = ideal_capture(rig, tag);
  cv::Mat noise(ideal.size(), CV_32FC3);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(1.0), cv::Scalar::all(kNoise));
  return cv::max(ideal.mul(noise), 0.0);
}

// The scene with its fisheye at `size` × `size` pixels (the same field of view).
BenchCase sim_case(const SceneOptions& options, int size, double theta_max_rad) {
  SceneOptions sized = options;
  sized.fisheye.width = size;
  sized.fisheye.height = size;
  auto rig = std::make_shared<const SimRig>(sized);
  const FisheyeCamera& cam1 = rig->fisheye_camera("C1");
  const FisheyeCamera& cam2 = rig->fisheye_camera("C2");
  BenchCase c;
  c.c1 = FisheyeCapture{sim_capture(*rig, "C1", 1), cam1};
  c.c2 = FisheyeCapture{sim_capture(*rig, "C2", 2), cam2};
  c.bracket1 = sim_bracket_frames(*rig, "C1");
  c.bracket2 = sim_bracket_frames(*rig, "C2");
  c.merger = std::make_shared<const BracketMerger>(c.bracket1);
  c.merged_scale = merged_scale(c.merger->merge(c.bracket1).radiance, ideal_capture(*rig, "C1"), cam1, theta_max_rad);
  c.truth = sim_map_truth(rig, cam1, cam2, theta_max_rad);
  return c;
}

// The accuracy figures of one map against its case's truth.
nlohmann::json accuracy(const RadianceMap& map, const MapBuildTrace& trace, const BenchCase& bench_case, double scale) {
  const MapTruth& truth = bench_case.truth;
  const FisheyeCamera& cam1 = bench_case.c1->camera;
  const FisheyeCamera& cam2 = bench_case.c2->camera;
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
  const LampCornerError lamp = lamp_corner_rel(map, truth, c1, cam2.pose().position_m);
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
          {"lamp_corner_rel", lamp.worst},
          {"lamp_corner_rel_median", lamp.median},
          {"lamp_corners", lamp.corners},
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
    const BenchCase bench_case = scene ? sim_case(*scene, size, theta_max) : synthetic_case(SyntheticRoom{}, size, falloff);
    const MapTruth& truth = bench_case.truth;
    RadianceMapBuilder builder(falloff);
    for (int count : counts) {
      MapOptions mo;
      mo.feature_count = count;
      mo.ground_height_m = truth.room_min.z();  // the floor, as the daemon's config gives it
      const nlohmann::json params = {{"image_px", size}, {"feature_count", count}, {"scene", truth.scene}};
      using StageRuns = std::vector<std::vector<std::pair<std::string, double>>>;
      // The captures "omnilux" builds from: merged from the brackets each run, or the ideal.
      FisheyeCapture fev1 = *bench_case.c1, fev2 = *bench_case.c2;
      // Starts a run's stage times with the merge's.
      const auto merge = [&](StageRuns& runs) {
        runs.emplace_back();
        if (!bench_case.merger) return;
        const auto start = std::chrono::steady_clock::now();
        BracketMerger::Merged m1 = bench_case.merger->merge(bench_case.bracket1);
        BracketMerger::Merged m2 = bench_case.merger->merge(bench_case.bracket2);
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
      report.add({"omnilux", params, timing.median_ms, accuracy(map, trace, bench_case, bench_case.merger ? bench_case.merged_scale : 1)});
      add_stage_rows(report, "omnilux", params, stage_runs);

      if (bench_case.merger) {
        RadianceMap ideal;
        MapBuildTrace ideal_trace;
        const Timing ideal_timing = time_runs(repeats, [&] { ideal = builder.build(*bench_case.c1, *bench_case.c2, mo, &ideal_trace); });
        report.add({"omnilux/ideal-hdr", params, ideal_timing.median_ms, accuracy(ideal, ideal_trace, bench_case, 1)});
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
