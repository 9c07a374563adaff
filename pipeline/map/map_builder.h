// Builds the radiance map from two HDR fisheye images taken at known poses: falloff
// compensation, features, stereo, mesh, radiance and confidence, timed per stage.
//
// The two images are compensated and searched for features on two threads; the rest runs
// on the caller's. Throws omnilux::Error (kInvalidArgument) on images that
// do not fit their cameras; a scene with too little structure still gives a map (a
// ground plane under the distant environment) with a warning in its stats.
#pragma once

#include <memory>
#include <mutex>
#include <span>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/map/features.h"
#include "pipeline/map/fisheye_camera.h"
#include "pipeline/map/lens_falloff.h"
#include "pipeline/map/map_options.h"
#include "pipeline/map/radiance_map.h"
#include "pipeline/map/stereo.h"

namespace omnilux {

// One capture: a merged HDR fisheye image (CV_32FC3, B, G, R, linear, before the falloff
// compensation), the posed camera that took it, and the merge's per-pixel flags
// (CV_8UC1 HdrFlag bits of pipeline/hdr/hdr_merge.h; empty: none known).
struct FisheyeCapture {
  FisheyeCapture(cv::Mat hdr_image, FisheyeCamera posed_camera, cv::Mat merge_flags = cv::Mat())
      : hdr(std::move(hdr_image)), camera(std::move(posed_camera)), flags(std::move(merge_flags)) {}

  cv::Mat hdr;
  FisheyeCamera camera;
  cv::Mat flags;
};

// What the stages saw, for debug images and the benchmark's accuracy figures.
struct MapBuildTrace {
  std::vector<Feature> features1;
  std::vector<Feature> features2;
  std::vector<StereoPoint> matches;  // all triangulated matches, before spike removal
  cv::Mat fev2_radiance;             // compensated FEV2 and its mask
  cv::Mat fev2_mask;
};

// Builds maps with one lens falloff, keeping what depends only on the lens (a
// FalloffTable per camera model and θ_max, and the mask features are searched in)
// across builds: the daemon rebuilds its map many times with the same lenses. The maps
// are bit for bit those of build_radiance_map. Thread-safe; builds do not wait on each
// other beyond the table lookup.
class RadianceMapBuilder {
 public:
  explicit RadianceMapBuilder(LensFalloff falloff) : falloff_(std::move(falloff)) {}

  // `extra`: captures at further positions (C3 ...). FEV1's lamps that C1 and C2 see too
  // close to their baseline to triangulate are matched against them instead (the mesh
  // stays FEV1–FEV2's); stats.bright_blobs_near_baseline says when they would help.
  RadianceMap build(const FisheyeCapture& fev1, const FisheyeCapture& fev2, const MapOptions& options,
                    MapBuildTrace* trace = nullptr, std::span<const FisheyeCapture> extra = {});

  // How many lens tables were computed so far (one per camera model and θ_max in use).
  int tables_built() const;

  struct LensTables;  // a FalloffTable and the feature search mask of its mask

 private:
  std::shared_ptr<const LensTables> tables_for(const FisheyeCamera& camera, double theta_max_rad);
  // The stereo points of FEV1's features of `blobs` against the further views, each
  // lamp from the first view that triangulates it (feature2 is -1: not FEV2's).
  std::vector<StereoPoint> match_from_extra_views(const std::vector<Feature>& f1, const std::vector<int>& blobs,
                                                  const FisheyeCamera& cam1, std::span<const FisheyeCapture> extra,
                                                  double theta_max, const MapOptions& options);

  LensFalloff falloff_;
  mutable std::mutex mutex_;
  std::vector<std::shared_ptr<const LensTables>> tables_;  // most recently used last
  int tables_built_ = 0;
};

// A build with a fresh RadianceMapBuilder: for one map of a lens.
RadianceMap build_radiance_map(const FisheyeCapture& fev1, const FisheyeCapture& fev2, const MapOptions& options,
                               const LensFalloff& falloff, MapBuildTrace* trace = nullptr,
                               std::span<const FisheyeCapture> extra = {});

}  // namespace omnilux
