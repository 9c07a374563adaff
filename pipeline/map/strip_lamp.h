// The corners of a strip lamp (a fluorescent tube's diffuser) in an HDR image.
//
// A strip a few pixels wide has no corner a corner detector can place: the two corners
// of an end fall in one window, and a polygon fit to its outline merges them. Each end
// is instead fitted with a model of what the pixels record: the area of each pixel
// covered by a half-infinite strip (centre line, width, the end's position and its
// skew against the axis, the fisheye's local shear) times the diffuser's level over a
// background, by Levenberg–Marquardt with exact derivatives of the clipped pixel areas.
// On noise-free images the corners come out within a few hundredths of a pixel at any
// orientation and phase on the pixel grid; line integrals of the coverage across and
// along the strip, or its half-height crossings, are off by 0.1 to 0.4 px on the same
// images (bilinear sampling of box-filtered pixels is not a blur at every phase).
#pragma once

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace omnilux {

// A blob at least this many times longer than wide, and at most kStripMaxWidthPx wide,
// is a strip; a wider one has corners far enough apart for a polygon fit.
inline constexpr double kStripMinAspect = 4.0;
inline constexpr double kStripMaxWidthPx = 12.0;

struct StripCorners {
  bool strip = false;                   // the blob is a strip
  std::vector<Eigen::Vector2d> corners;  // two per end that fitted
};

// `luminance` (CV_32FC1, linear), `labels` (CV_32SC1, connected components of the bright
// pixels), `valid` (CV_8UC1: pixels that may be used), the blob's label, bounding box and
// outer contour. An end cut by the mask or the image, or whose fit diverged or left a
// poor residual (an occluder's edge at a steep angle), gives no corners.
StripCorners strip_lamp_corners(const cv::Mat& luminance, const cv::Mat& labels, const cv::Mat& valid, int label,
                                const cv::Rect& box, const std::vector<cv::Point>& contour);

}  // namespace omnilux
