// Features of an HDR fisheye image (the paper's Section III-A): Tomasi–Kanade corners
// of its log-radiance, refined to subpixel, plus the centroids and corners of bright
// blobs (lamps, windows), the direct light sources that matter most. A thin blob (a tube
// lamp) has its ends' corners fitted (pipeline/map/strip_lamp.h) and no plain corner on or
// next to it; a wider one the corners of its outline's polygon.
#pragma once

#include <array>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "pipeline/map/map_options.h"

namespace omnilux {

enum class FeatureKind {
  kCorner,        // Tomasi–Kanade corner of the log-radiance
  kBlobCentroid,  // radiance-weighted centroid of a bright blob
  kBlobCorner,    // corner of a bright blob's outline
};

// Side of the square patch of log-luminance that describes a feature's appearance.
inline constexpr int kPatchSide = 7;

struct Feature {
  Eigen::Vector2d pixel;  // subpixel position
  FeatureKind kind = FeatureKind::kCorner;
  int blob = -1;  // the bright blob a blob feature belongs to (its label in the image); -1: a corner
  float log_radiance = 0;  // mean natural log of the luminance over the patch
  // The patch's log-luminance around `pixel` (bilinear, 1 px apart, row by row), minus its
  // mean, scaled to unit norm (all zero on a flat patch): a dot product of two is their
  // normalised cross-correlation.
  std::array<float, kPatchSide * kPatchSide> patch{};
};

// Normalised cross-correlation of two features' patches, in [-1, 1]; 0 if either is flat.
float patch_ncc(const Feature& a, const Feature& b);

// A blob is "bright" when its luminance exceeds this many times its surroundings (or
// the image's median, whichever is less): lamps and daylit windows are one to three
// orders of magnitude above the walls.
inline constexpr double kBrightBlobContrast = 10.0;
// ... or this many times its immediate surroundings alone: a lamp in a room a daylit
// window lights is only several times the walls (and the median), but still that much
// above the ceiling right around it, where a lit wall is not above its own.
inline constexpr double kBrightBlobLocalContrast = 4.0;

// Where features are looked for within `mask` (CV_8UC1): the mask eroded so that the
// edge of the masked rim (a strong, curved log edge) is never inside a corner window.
cv::Mat feature_search_mask(const cv::Mat& mask);

// `radiance` is an HDR image (CV_32FC3 B, G, R, or CV_32FC1), `mask` (CV_8UC1, may be
// empty: all valid) marks trusted pixels. Corners closer than feature_min_distance_px to a
// blob corner are dropped in its favour. `search_mask`: feature_search_mask(mask) when the
// caller keeps it (a lens's mask is the same for every image); empty: computed here.
// Deterministic. Throws omnilux::Error (kInvalidArgument) on a wrong image type.
// `blob_labels` (optional) receives the bright blobs' labels per pixel (CV_32SC1, 0:
// none), the Feature::blob of their features.
std::vector<Feature> detect_features(const cv::Mat& radiance, const cv::Mat& mask, const MapOptions& options,
                                     const cv::Mat& search_mask = {}, cv::Mat* blob_labels = nullptr);

// Natural log of the luminance (Rec. 709 weights) plus a floor of a hundredth of the
// median luminance, so that noise in the dark does not turn into strong log edges.
// Masked pixels get the floor's log.
cv::Mat log_luminance(const cv::Mat& radiance, const cv::Mat& mask);

}  // namespace omnilux
