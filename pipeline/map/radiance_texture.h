// The radiance of the map's mesh (the paper's Section III-B) and its self-check: each
// vertex takes the compensated FEV1 radiance where FEV1 sees it; each triangle is then
// reprojected into the compensated FEV2, and the photometric residual between the two
// views becomes the triangle's confidence. A wrong triangle (a bad match, a surface
// bridging a depth step, an occlusion) shows other things to FEV2. The same residuals,
// against the two views' angles off their axes, check the lens falloff model: a lens
// that falls off more than the model shows every point darker to the camera that sees it
// farther off its axis (stats.falloff_slope).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/map/fisheye_camera.h"
#include "pipeline/map/radiance_map.h"

namespace omnilux {

// Relative photometric residual |Y1 − Y2| / (max(Y1, Y2) + floor) at which confidence
// reaches 0 (linear from 1 at no residual); half the radiance wrong is no confidence.
inline constexpr double kZeroConfidenceResidual = 0.5;

// A vertex FEV1 does not see takes no value brighter than this many times the median
// seen vertex (a lamp or a window at the mesh's edge does not run down the wall below
// it).
inline constexpr double kFillBrightFactor = 4.0;

// Fills map.vertex_radiance_rgb from map.fev1_radiance (a band vertex it does not see:
// its column's horizon radiance; other unseen vertices: the mean of their seen
// neighbours, ring by ring) and map.triangle_confidence
// (and stats.mean_confidence) from the FEV2 image. `fev2_radiance`: compensated
// CV_32FC3 (B, G, R) with its mask. Triangles FEV2 does not see get confidence 0.
// `clipped1`, `clipped2` (CV_8UC1, non-zero: saturated in every frame; empty: none):
// where either view is clipped the two agree for want of a measurement, not because
// the radiance is right, and the sample counts as no agreement.
// One sample of the falloff check: a mesh point's angles off FEV1's and FEV2's axes
// (radians) and the log of its luminance ratio between the two compensated views.
struct FalloffSample {
  double theta1 = 0, theta2 = 0, log_ratio = 0;
};

// `samples` (optional) receives the falloff check's samples.
void texture_and_confidence(const cv::Mat& fev2_radiance, const cv::Mat& fev2_mask, RadianceMap& map,
                            const cv::Mat& clipped1 = cv::Mat(), const cv::Mat& clipped2 = cv::Mat(),
                            std::vector<FalloffSample>* samples = nullptr);

// The lens's falloff beyond the model from the falloff check's samples:
// log(Y1 / Y2) = b + Σ_{k=1..degree} a_k (θ1^{2k} − θ2^{2k}), least squares with outliers
// trimmed. Empty when too few samples are usable.
inline constexpr int kFalloffFitDegree = 2;
FalloffCorrection fit_falloff_correction(const std::vector<FalloffSample>& samples, int degree = kFalloffFitDegree);

}  // namespace omnilux
