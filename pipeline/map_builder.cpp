#include "pipeline/map_builder.h"

#include <chrono>
#include <cmath>
#include <numbers>
#include <string>

#include "core/error.h"
#include "core/log.h"
#include "pipeline/mesh.h"
#include "pipeline/radiance_texture.h"

namespace omnilux {
namespace {

// Fewer triangulated points than this make a coarse room: worth a warning.
constexpr int kFewPoints = 30;

class StageTimer {
 public:
  explicit StageTimer(MapBuildStats& stats) : stats_(stats), start_(std::chrono::steady_clock::now()) {}
  void lap(const char* stage) {
    const auto now = std::chrono::steady_clock::now();
    stats_.stage_ms.emplace_back(stage, std::chrono::duration<double, std::milli>(now - start_).count());
    start_ = now;
  }

 private:
  MapBuildStats& stats_;
  std::chrono::steady_clock::time_point start_;
};

void check_capture(const FisheyeCapture& c, const char* name) {
  const auto& in = c.camera.intrinsics();
  if (c.hdr.type() != CV_32FC3) {
    throw Error(ErrorCode::kInvalidArgument, std::string(name) + ": expected a CV_32FC3 HDR image");
  }
  if (c.hdr.cols != in.width || c.hdr.rows != in.height) {
    throw Error(ErrorCode::kInvalidArgument, std::string(name) + ": image size " + std::to_string(c.hdr.cols) + "x" +
                                                 std::to_string(c.hdr.rows) + " differs from its camera's " +
                                                 std::to_string(in.width) + "x" + std::to_string(in.height));
  }
}

}  // namespace

RadianceMap build_radiance_map(const FisheyeCapture& fev1, const FisheyeCapture& fev2, const MapOptions& options,
                               const LensFalloff& falloff, MapBuildTrace* trace) {
  check_capture(fev1, "FEV1");
  check_capture(fev2, "FEV2");
  RadianceMap map;
  MapBuildStats& stats = map.stats;
  StageTimer timer(stats);
  map.fev1 = fev1.camera;
  map.fev2 = fev2.camera;
  map.ground_height_m = options.ground_height_m;

  const double theta_max = options.theta_max_deg * std::numbers::pi / 180.0;
  MaskedImage c1 = falloff.compensate(fev1.hdr, fev1.camera, theta_max);
  MaskedImage c2 = falloff.compensate(fev2.hdr, fev2.camera, theta_max);
  // Non-finite radiance (a broken merge) is masked, never propagated.
  for (MaskedImage* c : {&c1, &c2}) {
    for (int y = 0; y < c->image.rows; ++y) {
      auto* px = c->image.ptr<cv::Vec3f>(y);
      auto* m = c->mask.ptr<uchar>(y);
      for (int x = 0; x < c->image.cols; ++x) {
        if (std::isfinite(px[x][0]) && std::isfinite(px[x][1]) && std::isfinite(px[x][2])) continue;
        px[x] = cv::Vec3f(0, 0, 0);
        m[x] = 0;
      }
    }
  }
  timer.lap("falloff");

  std::vector<Feature> f1 = detect_features(c1.image, c1.mask, options);
  std::vector<Feature> f2 = detect_features(c2.image, c2.mask, options);
  for (const auto& f : f1) stats.blob_points_fev1 += f.kind != FeatureKind::kCorner;
  for (const auto& f : f2) stats.blob_points_fev2 += f.kind != FeatureKind::kCorner;
  stats.features_fev1 = static_cast<int>(f1.size());
  stats.features_fev2 = static_cast<int>(f2.size());
  timer.lap("features");

  std::vector<StereoPoint> matches = match_and_triangulate(f1, fev1.camera, f2, fev2.camera, options, stats);
  timer.lap("matching");

  build_mesh(matches, f1, fev1.camera, options, map, stats);
  timer.lap("mesh");

  map.fev1_radiance = c1.image;
  map.fev1_mask = c1.mask;
  texture_and_confidence(c2.image, c2.mask, map);
  timer.lap("texture");

  if (stats.points < kFewPoints) {
    stats.warnings.push_back("few triangulated points (" + std::to_string(stats.points) + "): the room is coarse");
  }
  auto log = module_logger("pipeline");
  for (const auto& w : stats.warnings) log->warn("radiance map: {}", w);

  if (trace) {
    trace->features1 = std::move(f1);
    trace->features2 = std::move(f2);
    trace->matches = std::move(matches);
    trace->fev2_radiance = c2.image;
    trace->fev2_mask = c2.mask;
  }
  return map;
}

}  // namespace omnilux
