#include "pipeline/map_builder.h"

#include <algorithm>
#include <chrono>
#include <future>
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

// Lens tables kept per builder: FEV1 and FEV2 share one lens, a reload may change
// θ_max; a handful covers any rig without growing on a stream of changing options.
constexpr std::size_t kMaxLensTables = 4;

// Masks non-finite radiance (a broken merge) instead of propagating it; true if any was.
bool mask_non_finite(MaskedImage& c) {
  bool any = false;
  for (int y = 0; y < c.image.rows; ++y) {
    auto* px = c.image.ptr<cv::Vec3f>(y);
    auto* m = c.mask.ptr<uchar>(y);
    for (int x = 0; x < c.image.cols; ++x) {
      if (!m[x] || (std::isfinite(px[x][0]) && std::isfinite(px[x][1]) && std::isfinite(px[x][2]))) continue;
      px[x] = cv::Vec3f(0, 0, 0);
      m[x] = 0;
      any = true;
    }
  }
  return any;
}

// Runs f(0) on a second thread and f(1) on this one; rethrows the first failure.
template <class F>
void on_two_threads(F f) {
  auto other = std::async(std::launch::async, f, 0);
  std::exception_ptr failure;
  try {
    f(1);
  } catch (...) {
    failure = std::current_exception();
  }
  other.get();  // throws FEV1's failure first
  if (failure) std::rethrow_exception(failure);
}

}  // namespace

struct RadianceMapBuilder::LensTables {
  FalloffTable falloff;
  cv::Mat search_mask;  // feature_search_mask(falloff.mask())
};

int RadianceMapBuilder::tables_built() const {
  std::lock_guard lock(mutex_);
  return tables_built_;
}

std::shared_ptr<const RadianceMapBuilder::LensTables> RadianceMapBuilder::tables_for(const FisheyeCamera& camera,
                                                                                   double theta_max_rad) {
  std::lock_guard lock(mutex_);
  const auto hit = std::find_if(tables_.begin(), tables_.end(), [&](const auto& t) {
    return t->falloff.intrinsics() == camera.intrinsics() && t->falloff.theta_max_rad() == theta_max_rad;
  });
  if (hit != tables_.end()) {
    std::rotate(hit, hit + 1, tables_.end());
    return tables_.back();
  }
  FalloffTable table(falloff_, camera, theta_max_rad);
  cv::Mat search = feature_search_mask(table.mask());
  auto made = std::make_shared<const LensTables>(LensTables{std::move(table), std::move(search)});
  if (tables_.size() == kMaxLensTables) tables_.erase(tables_.begin());
  tables_.push_back(made);
  ++tables_built_;
  return made;
}

RadianceMap RadianceMapBuilder::build(const FisheyeCapture& fev1, const FisheyeCapture& fev2, const MapOptions& options,
                                      MapBuildTrace* trace) {
  check_capture(fev1, "FEV1");
  check_capture(fev2, "FEV2");
  RadianceMap map;
  MapBuildStats& stats = map.stats;
  StageTimer timer(stats);
  map.fev1 = fev1.camera;
  map.fev2 = fev2.camera;
  map.ground_height_m = options.ground_height_m;

  const double theta_max = options.theta_max_deg * std::numbers::pi / 180.0;
  const FisheyeCapture* captures[2] = {&fev1, &fev2};
  std::shared_ptr<const LensTables> tables[2];
  MaskedImage compensated[2];
  bool lens_mask[2] = {true, true};  // the mask is the lens's: its search mask applies
  on_two_threads([&](int k) {
    tables[k] = tables_for(captures[k]->camera, theta_max);
    compensated[k] = tables[k]->falloff.compensate(captures[k]->hdr);
    lens_mask[k] = !mask_non_finite(compensated[k]);
  });
  MaskedImage& c1 = compensated[0];
  MaskedImage& c2 = compensated[1];
  timer.lap("falloff");

  std::vector<Feature> features[2];
  on_two_threads([&](int k) {
    features[k] = detect_features(compensated[k].image, compensated[k].mask, options,
                                  lens_mask[k] ? tables[k]->search_mask : cv::Mat());
  });
  std::vector<Feature>& f1 = features[0];
  std::vector<Feature>& f2 = features[1];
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

RadianceMap build_radiance_map(const FisheyeCapture& fev1, const FisheyeCapture& fev2, const MapOptions& options,
                               const LensFalloff& falloff, MapBuildTrace* trace) {
  return RadianceMapBuilder(falloff).build(fev1, fev2, options, trace);
}

}  // namespace omnilux
