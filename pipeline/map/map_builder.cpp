#include "pipeline/map/map_builder.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <future>
#include <numbers>
#include <set>
#include <string>
#include <tuple>

#include "core/error.h"
#include "core/log.h"
#include "pipeline/hdr/hdr_merge.h"
#include "pipeline/map/map_lamps.h"
#include "pipeline/map/mesh.h"
#include "pipeline/map/radiance_texture.h"

#include <opencv2/core/utility.hpp>

namespace omnilux {
namespace {

// Fewer triangulated points than this make a coarse room: worth a warning.
constexpr int kFewPoints = 30;
// More of the field than this clipped in every frame (a window or a lamp brighter than
// the shortest exposure can hold) is worth a warning: the light it stands for is
// measured short.
constexpr double kClippedWarnFraction = 1e-3;
// ... as are those that hold kClippedShareOfNote of the light (radiance_map.h).
// A falloff slope (radiance_map.h) is worth a warning when it is this many standard
// errors from 0 and would make the map more than 18 % too dark or bright at 80° off the
// axis (θ² = 1.95 rad²: 0.1 per rad²). On the sim's scenes through the lens the model
// fits, the slope stays within ±0.035 at 1024² and ±0.06 at 256² (the texture sampled
// at two scales, mesh points off the surface where the light varies fast); the
// vignetted lens gives -0.43 to -0.5.
constexpr double kFalloffSlopeSigmas = 4.0;
constexpr double kFalloffSlopeWarn = 0.1;
constexpr double kCheckThetaRad = 80.0 * std::numbers::pi / 180.0;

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
  if (!c.flags.empty() && (c.flags.type() != CV_8UC1 || c.flags.size() != c.hdr.size())) {
    throw Error(ErrorCode::kInvalidArgument, std::string(name) + ": the merge's flags must be CV_8UC1 of the image's size");
  }
}

// The bright blobs of FEV1 and those none of whose points (centroid, corners) found a
// stereo point: a lamp along the baseline, at the horizon, or that one camera does not
// see. (A blob's centroid alone is a poor test: a strip's or a window's image centroid
// is not the image of one point of it, and often misses the angular tolerance.)
void count_untriangulated_blobs(const std::vector<Feature>& f1, const std::vector<StereoPoint>& matches,
                                MapBuildStats& stats) {
  std::set<int> blobs, triangulated;
  for (const auto& f : f1) {
    if (f.blob >= 0) blobs.insert(f.blob);
  }
  for (const auto& m : matches) {
    const int blob = f1[static_cast<std::size_t>(m.feature1)].blob;
    if (blob >= 0) triangulated.insert(blob);
  }
  stats.bright_blobs_fev1 = static_cast<int>(blobs.size());
  stats.bright_blobs_untriangulated = static_cast<int>(blobs.size() - triangulated.size());
}

// The pixels within the lens's mask that the merge flagged clipped (saturated in every
// frame: their radiance is a lower bound), and their fraction of the mask.
std::pair<cv::Mat, double> clipped_pixels(const FisheyeCapture& c, const cv::Mat& mask) {
  if (c.flags.empty()) return {cv::Mat(), 0.0};
  cv::Mat clipped;
  cv::bitwise_and(c.flags, cv::Scalar(kHdrClipped), clipped);
  clipped.setTo(0, mask == 0);
  const int field = cv::countNonZero(mask);
  return {clipped, field > 0 ? static_cast<double>(cv::countNonZero(clipped)) / field : 0.0};
}

// FEV1's bright blobs without a triangulated point whose direction from C1 is within
// kNearBaselineDeg of the C1–C2 baseline (either way): there the two views' rays are
// all but parallel, and no depth comes of them.
std::vector<int> blobs_near_baseline(const std::vector<Feature>& f1, const std::vector<StereoPoint>& matches,
                                     const FisheyeCamera& cam1, const FisheyeCamera& cam2) {
  std::set<int> triangulated;
  for (const StereoPoint& m : matches) {
    const int blob = f1[static_cast<std::size_t>(m.feature1)].blob;
    if (blob >= 0) triangulated.insert(blob);
  }
  const Eigen::Vector3d baseline = (cam2.pose().position_m - cam1.pose().position_m).normalized();
  const double cos_near = std::cos(kNearBaselineDeg * std::numbers::pi / 180.0);
  std::set<int> near;
  for (const Feature& f : f1) {
    if (f.kind != FeatureKind::kBlobCentroid || triangulated.count(f.blob)) continue;
    const auto ray = cam1.ray(f.pixel);
    if (ray && std::abs(ray->direction.dot(baseline)) >= cos_near) near.insert(f.blob);
  }
  return {near.begin(), near.end()};
}

// The share of the light FEV1 measures (luminance times solid angle, sin θ / θ per
// pixel of an equidistant lens) in its clipped pixels, at their lower bound.
double clipped_flux_share(const MaskedImage& image, const cv::Mat& clipped, const cv::Mat& theta) {
  if (clipped.empty()) return 0;
  double all = 0, in_clipped = 0;
  for (int y = 0; y < image.image.rows; ++y) {
    const auto* v = image.image.ptr<cv::Vec3f>(y);
    const auto* m = image.mask.ptr<uchar>(y);
    const auto* c = clipped.ptr<uchar>(y);
    const auto* t = theta.ptr<float>(y);
    for (int x = 0; x < image.image.cols; ++x) {
      if (!m[x]) continue;
      const double w = t[x] > 0 ? std::sin(t[x]) / t[x] : 1.0;
      const double flux = w * luminance(Eigen::Vector3f(v[x][2], v[x][1], v[x][0]));
      all += flux;
      if (c[x]) in_clipped += flux;
    }
  }
  return all > 0 ? in_clipped / all : 0;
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

// Whether a falloff check (radiance_map.h) finds the lens otherwise than the model.
bool falloff_mismatch(double slope, double sigma) {
  return sigma > 0 && std::abs(slope) > kFalloffSlopeSigmas * sigma && std::abs(slope) > kFalloffSlopeWarn;
}
bool falloff_mismatch(const MapBuildStats& stats) { return falloff_mismatch(stats.falloff_slope, stats.falloff_slope_sigma); }

// Divides a compensated image by the fitted falloff at each pixel's angle.
void apply_falloff_correction(const FalloffCorrection& correction, const cv::Mat& theta, MaskedImage& image) {
  cv::parallel_for_(cv::Range(0, image.image.rows), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      const float* t = theta.ptr<float>(y);
      const uchar* m = image.mask.ptr<uchar>(y);
      auto* px = image.image.ptr<cv::Vec3f>(y);
      for (int x = 0; x < image.image.cols; ++x) {
        if (m[x]) px[x] /= static_cast<float>(correction.factor(t[x]));
      }
    }
  });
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
  cv::Mat theta;        // CV_32F, each pixel's angle off the axis (a fitted falloff's argument)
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
  auto made = std::make_shared<const LensTables>(LensTables{std::move(table), std::move(search), camera.theta_map()});
  if (tables_.size() == kMaxLensTables) tables_.erase(tables_.begin());
  tables_.push_back(made);
  ++tables_built_;
  return made;
}

std::vector<StereoPoint> RadianceMapBuilder::match_from_extra_views(const std::vector<Feature>& f1,
                                                                     const std::vector<int>& blobs,
                                                                     const FisheyeCamera& cam1,
                                                                     std::span<const FisheyeCapture> extra,
                                                                     double theta_max, const MapOptions& options) {
  std::vector<StereoPoint> out;
  std::set<int> left(blobs.begin(), blobs.end());
  for (const FisheyeCapture& view : extra) {
    if (left.empty()) break;
    // FEV1's features of the lamps still without a point, matched against this view's.
    std::vector<Feature> subset;
    std::vector<int> index;
    for (std::size_t i = 0; i < f1.size(); ++i) {
      if (f1[i].blob >= 0 && left.count(f1[i].blob)) subset.push_back(f1[i]), index.push_back(static_cast<int>(i));
    }
    const std::shared_ptr<const LensTables> tables = tables_for(view.camera, theta_max);
    MaskedImage compensated = tables->falloff.compensate(view.hdr);
    const bool lens_mask = !mask_non_finite(compensated);
    const std::vector<Feature> features =
        detect_features(compensated.image, compensated.mask, options, lens_mask ? tables->search_mask : cv::Mat());
    MapBuildStats ignored;
    for (StereoPoint m : match_and_triangulate(subset, cam1, features, view.camera, options, ignored)) {
      m.feature1 = index[static_cast<std::size_t>(m.feature1)];
      m.feature2 = -1;  // not FEV2's
      left.erase(f1[static_cast<std::size_t>(m.feature1)].blob);
      out.push_back(m);
    }
  }
  return out;
}

RadianceMap RadianceMapBuilder::build(const FisheyeCapture& fev1, const FisheyeCapture& fev2, const MapOptions& options,
                                      MapBuildTrace* trace, std::span<const FisheyeCapture> extra) {
  check_capture(fev1, "FEV1");
  check_capture(fev2, "FEV2");
  for (std::size_t k = 0; k < extra.size(); ++k) check_capture(extra[k], ("FEV" + std::to_string(k + 3)).c_str());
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
  cv::Mat blob_labels1;
  on_two_threads([&](int k) {
    features[k] = detect_features(compensated[k].image, compensated[k].mask, options,
                                  lens_mask[k] ? tables[k]->search_mask : cv::Mat(), k == 0 ? &blob_labels1 : nullptr);
  });
  std::vector<Feature>& f1 = features[0];
  std::vector<Feature>& f2 = features[1];
  for (const auto& f : f1) stats.blob_points_fev1 += f.kind != FeatureKind::kCorner;
  for (const auto& f : f2) stats.blob_points_fev2 += f.kind != FeatureKind::kCorner;
  stats.features_fev1 = static_cast<int>(f1.size());
  stats.features_fev2 = static_cast<int>(f2.size());
  timer.lap("features");

  std::vector<StereoPoint> matches = match_and_triangulate(f1, fev1.camera, f2, fev2.camera, options, stats);
  // Lamps along the baseline: from the further views, for the lamps only.
  std::vector<StereoPoint> lamp_matches = matches;
  const std::vector<int> near_baseline = blobs_near_baseline(f1, matches, fev1.camera, fev2.camera);
  stats.bright_blobs_near_baseline = static_cast<int>(near_baseline.size());
  if (!near_baseline.empty() && !extra.empty()) {
    const std::vector<StereoPoint> more = match_from_extra_views(f1, near_baseline, fev1.camera, extra, theta_max, options);
    std::set<int> resolved;
    for (const StereoPoint& m : more) resolved.insert(f1[static_cast<std::size_t>(m.feature1)].blob);
    stats.blobs_by_extra_view = static_cast<int>(resolved.size());
    lamp_matches.insert(lamp_matches.end(), more.begin(), more.end());
  }
  timer.lap("matching");
  count_untriangulated_blobs(f1, lamp_matches, stats);

  build_mesh(matches, f1, fev1.camera, options, map, stats);
  add_lamps(f1, lamp_matches, blob_labels1, c1.image, c1.mask, map, stats);
  timer.lap("mesh");

  map.fev1_radiance = c1.image;
  map.fev1_mask = c1.mask;
  const auto [clipped1, clipped_fraction1] = clipped_pixels(fev1, c1.mask);
  const auto [clipped2, clipped_fraction2] = clipped_pixels(fev2, c2.mask);
  stats.clipped_fraction_fev1 = clipped_fraction1;
  stats.clipped_fraction_fev2 = clipped_fraction2;
  map.fev1_clipped = clipped1;
  stats.clipped_flux_share_fev1 = clipped_flux_share(c1, clipped1, tables[0]->theta);
  std::vector<FalloffSample> falloff_samples;
  texture_and_confidence(c2.image, c2.mask, map, clipped1, clipped2, &falloff_samples);
  if (options.falloff_fit == FalloffFit::kAlways || (options.falloff_fit == FalloffFit::kAuto && falloff_mismatch(stats))) {
    const double slope = stats.falloff_slope, sigma = stats.falloff_slope_sigma;
    FalloffCorrection correction = fit_falloff_correction(falloff_samples);
    if (!correction.empty()) {
      on_two_threads([&](int k) { apply_falloff_correction(correction, tables[k]->theta, compensated[k]); });
      for (MapLamp& lamp : map.lamps) {
        // The radiance around it was read before the correction: at its angle, as the pixels were.
        const auto px = fev1.camera.project_world(lamp.point);
        const auto theta = px ? fev1.camera.theta_of_pixel(*px) : std::nullopt;
        if (theta) lamp.background_rgb /= static_cast<float>(correction.factor(*theta));
      }
      texture_and_confidence(c2.image, c2.mask, map, clipped1, clipped2);
      map.falloff_correction = std::move(correction);
      // The stats keep the model's check; the corrected one is the residual.
      stats.falloff_residual_slope = stats.falloff_slope;
      stats.falloff_residual_sigma = stats.falloff_slope_sigma;
      stats.falloff_slope = slope;
      stats.falloff_slope_sigma = sigma;
      char text[500];
      std::snprintf(text, sizeof text,
                    "the lens falls off otherwise than map.falloff says (FEV1 against FEV2: %+.3f ± %.3f per rad² of "
                    "θ1² − θ2²): a correction fitted over %d mesh samples, %.2f at 80° off the axis, is applied "
                    "(%+.3f ± %.3f left); a measured flat field (map.falloff = \"flat_field\") does better (or the "
                    "merge's response is not the camera's: a curved one taken as linear also does this)",
                    slope, sigma, map.falloff_correction.samples, map.falloff_correction.factor(kCheckThetaRad),
                    stats.falloff_residual_slope, stats.falloff_residual_sigma);
      stats.warnings.push_back({map_warning::kFalloffFitted, text});
    }
  }
  timer.lap("texture");

  if (stats.points < kFewPoints) {
    stats.warnings.push_back(
        {map_warning::kFewPoints, "few triangulated points (" + std::to_string(stats.points) + "): the room is coarse"});
  }
  if (const int left = stats.bright_blobs_near_baseline - stats.blobs_by_extra_view; left > 0) {
    stats.warnings.push_back(
        {map_warning::kBlobNearBaseline,
         std::to_string(left) + " bright blob(s) lie within " + std::to_string(static_cast<int>(kNearBaselineDeg)) +
             "° of the C1–C2 baseline, where the two views give no depth: a further capture position off the "
             "baseline (a [[cameras.positions]] tagged C3) places them"});
  }
  if (stats.bright_blobs_untriangulated > 0) {
    stats.warnings.push_back({map_warning::kUntriangulatedBlobs,
                              std::to_string(stats.bright_blobs_untriangulated) + " of " +
                                  std::to_string(stats.bright_blobs_fev1) +
                                  " bright blobs (lamps, windows) FEV1 sees have no stereo point (along the "
                                  "baseline, at the horizon, or hidden from FEV2): the map lights from their "
                                  "direction as if from far away"});
  }
  // What is left of the mismatch: after the correction when one was applied.
  const bool corrected = !map.falloff_correction.empty();
  if (corrected ? falloff_mismatch(stats.falloff_residual_slope, stats.falloff_residual_sigma) : falloff_mismatch(stats)) {
    const double slope = corrected ? stats.falloff_residual_slope : stats.falloff_slope;
    const double sigma = corrected ? stats.falloff_residual_sigma : stats.falloff_slope_sigma;
    char text[400];
    std::snprintf(text, sizeof text,
                  "FEV1 and FEV2 disagree with the angle off the axis (%+.3f per rad² of θ1² − θ2², ± %.3f%s): the "
                  "lens falls off %s than the falloff model (map.falloff) says, the map %.0f %% too %s at 80° (or the "
                  "merge's response is not the camera's: a curved one taken as linear also does this)",
                  slope, sigma, corrected ? ", after the fitted correction" : "", slope < 0 ? "more" : "less",
                  100 * std::abs(std::expm1(slope * kCheckThetaRad * kCheckThetaRad)), slope < 0 ? "dark" : "bright");
    stats.warnings.push_back({map_warning::kFalloffMismatch, text});
  }
  for (const auto& [tag, fraction, share] : {std::tuple{"FEV1", clipped_fraction1, stats.clipped_flux_share_fev1},
                                              std::tuple{"FEV2", clipped_fraction2, 0.0}}) {
    if (fraction <= kClippedWarnFraction && share <= kClippedShareOfNote) continue;
    char share_text[80] = "";
    if (share > 0) std::snprintf(share_text, sizeof share_text, ", %.0f %% of what FEV1 measures at least", 100 * share);
    char text[300];
    std::snprintf(text, sizeof text,
                  "%s: %.3f %% of the field is saturated in every frame (its shortest exposure included): the light "
                  "there is a lower bound%s",
                  tag, 100 * fraction, share_text);
    stats.warnings.push_back({map_warning::kClipped, text});
  }
  auto log = module_logger("pipeline");
  for (const auto& w : stats.warnings) log->warn("radiance map: {} ({})", w.message, w.name);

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
                               const LensFalloff& falloff, MapBuildTrace* trace, std::span<const FisheyeCapture> extra) {
  return RadianceMapBuilder(falloff).build(fev1, fev2, options, trace, extra);
}

}  // namespace omnilux
