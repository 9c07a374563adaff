#include "pipeline/features.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "pipeline/strip_lamp.h"

namespace omnilux {
namespace {

// goodFeaturesToTrack's structure-tensor window: 5 px integrates enough gradient on
// noisy HDR data, 3 px (OpenCV's default) chases noise.
constexpr int kCornerBlockSize = 5;
// The mask is eroded by this much before corners are looked for, so that the edge of
// the masked rim (a strong, curved log edge) is never inside a corner window.
constexpr int kMaskMarginPx = kCornerBlockSize + 3;
// cornerSubPix half window and stopping rule: 0.01 px, or 40 iterations.
constexpr int kSubPixHalfWindow = 3;
constexpr double kSubPixEpsilonPx = 0.01;
constexpr int kSubPixIterations = 40;
// Floor of the luminance, relative to the median, before the log.
constexpr double kLogFloorRelMedian = 0.01;
// Blobs smaller than this are noise or a specular glint; below kBlobCornerMinArea only
// the centroid is kept (a handful of pixels has no outline worth its corners).
constexpr int kBlobMinAreaPx = 6;
constexpr int kBlobCornerMinAreaPx = 40;
// Outline simplification tolerance, as a fraction of the blob's perimeter: keeps the
// 4 corners of a panel lamp bent by the fisheye while dropping pixel staircases.
constexpr double kBlobPolygonEpsilonRel = 0.04;
constexpr int kBlobMaxCorners = 8;
constexpr int kPatchHalf = kPatchSide / 2;
// Corners are not looked for within this many pixels of a strip lamp: its edge is in
// their structure tensor's window up to a block away, its halo a little beyond.
constexpr int kStripClearancePx = kCornerBlockSize;
// A patch whose log-luminance varies less than this (norm over the patch) is flat.
constexpr double kFlatPatchNorm = 1e-6;

cv::Mat luminance(const cv::Mat& radiance) {
  if (radiance.channels() == 1) return radiance;
  cv::Mat y;
  cv::transform(radiance, y, cv::Matx13f(0.0722f, 0.7152f, 0.2126f));  // B, G, R
  return y;
}

float median_of(const cv::Mat& y, const cv::Mat& mask) {
  std::vector<float> values;
  values.reserve(static_cast<std::size_t>(y.total()));
  for (int r = 0; r < y.rows; ++r) {
    const auto* v = y.ptr<float>(r);
    const auto* m = mask.ptr<uchar>(r);
    for (int c = 0; c < y.cols; ++c) {
      if (m[c] && std::isfinite(v[c])) values.push_back(v[c]);
    }
  }
  if (values.empty()) return 0;
  auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

// log_luminance with the luminance and its median at hand.
cv::Mat log_of_luminance(const cv::Mat& y, const cv::Mat& mask, float median) {
  // A black or empty image still gets a finite log: the floor never goes to zero.
  constexpr float kAbsoluteFloor = 1e-12f;
  const float floor = std::max(static_cast<float>(kLogFloorRelMedian) * median, kAbsoluteFloor);
  cv::Mat out(y.size(), CV_32F);
  for (int r = 0; r < y.rows; ++r) {
    const auto* v = y.ptr<float>(r);
    const auto* m = mask.ptr<uchar>(r);
    auto* o = out.ptr<float>(r);
    for (int c = 0; c < y.cols; ++c) {
      const float value = (m[c] && std::isfinite(v[c])) ? std::max(v[c], 0.0f) : 0.0f;
      o[c] = value + floor;
    }
  }
  cv::log(out, out);  // vectorised, unlike std::log per pixel
  return out;
}

float bilinear(const cv::Mat& img, double x, double y) {
  x = std::clamp(x, 0.0, img.cols - 1.0);
  y = std::clamp(y, 0.0, img.rows - 1.0);
  const int x0 = std::min(static_cast<int>(x), img.cols - 2 < 0 ? 0 : img.cols - 2);
  const int y0 = std::min(static_cast<int>(y), img.rows - 2 < 0 ? 0 : img.rows - 2);
  const int x1 = std::min(x0 + 1, img.cols - 1);
  const int y1 = std::min(y0 + 1, img.rows - 1);
  const double ax = x - x0, ay = y - y0;
  return static_cast<float>((1 - ay) * ((1 - ax) * img.at<float>(y0, x0) + ax * img.at<float>(y0, x1)) +
                            ay * ((1 - ax) * img.at<float>(y1, x0) + ax * img.at<float>(y1, x1)));
}

// Fills the feature's mean log-radiance and its normalised patch.
void describe(const cv::Mat& log_y, Feature& f) {
  double sum = 0;
  int k = 0;
  for (int dy = -kPatchHalf; dy <= kPatchHalf; ++dy) {
    for (int dx = -kPatchHalf; dx <= kPatchHalf; ++dx) {
      f.patch[k] = bilinear(log_y, f.pixel.x() + dx, f.pixel.y() + dy);
      sum += f.patch[k++];
    }
  }
  const double mean = sum / static_cast<double>(f.patch.size());
  f.log_radiance = static_cast<float>(mean);
  double norm2 = 0;
  for (float& v : f.patch) {
    v = static_cast<float>(v - mean);
    norm2 += static_cast<double>(v) * v;
  }
  const double norm = std::sqrt(norm2);
  for (float& v : f.patch) v = norm > kFlatPatchNorm ? static_cast<float>(v / norm) : 0.0f;
}

}  // namespace

float patch_ncc(const Feature& a, const Feature& b) {
  float dot = 0;
  for (std::size_t i = 0; i < a.patch.size(); ++i) dot += a.patch[i] * b.patch[i];
  return dot;
}

cv::Mat log_luminance(const cv::Mat& radiance, const cv::Mat& mask_in) {
  const cv::Mat mask = mask_in.empty() ? cv::Mat(radiance.size(), CV_8U, cv::Scalar(255)) : mask_in;
  const cv::Mat y = luminance(radiance);
  return log_of_luminance(y, mask, median_of(y, mask));
}

cv::Mat feature_search_mask(const cv::Mat& mask) {
  cv::Mat inner;
  cv::erode(mask, inner, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * kMaskMarginPx + 1, 2 * kMaskMarginPx + 1}));
  return inner;
}

std::vector<Feature> detect_features(const cv::Mat& radiance, const cv::Mat& mask_in, const MapOptions& options,
                                     const cv::Mat& search_mask) {
  if (radiance.depth() != CV_32F || (radiance.channels() != 1 && radiance.channels() != 3)) {
    throw Error(ErrorCode::kInvalidArgument, "features: expected a CV_32FC1 or CV_32FC3 radiance image");
  }
  const cv::Mat mask = mask_in.empty() ? cv::Mat(radiance.size(), CV_8U, cv::Scalar(255)) : mask_in;
  if (mask.size() != radiance.size() || mask.type() != CV_8UC1) {
    throw Error(ErrorCode::kInvalidArgument, "features: mask must be CV_8UC1 of the image's size");
  }
  if (!search_mask.empty() && (search_mask.size() != radiance.size() || search_mask.type() != CV_8UC1)) {
    throw Error(ErrorCode::kInvalidArgument, "features: search mask must be CV_8UC1 of the image's size");
  }
  const cv::Mat y = luminance(radiance);
  const float median = median_of(y, mask);
  const cv::Mat log_y = log_of_luminance(y, mask, median);
  const cv::Mat inner = search_mask.empty() ? feature_search_mask(mask) : search_mask;
  const cv::TermCriteria subpix(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, kSubPixIterations, kSubPixEpsilonPx);
  const cv::Size subpix_window(kSubPixHalfWindow, kSubPixHalfWindow);

  std::vector<Feature> features;
  // The strip lamps' pixels: no corner of the log-radiance is looked for on or next to
  // them. A strip's outline has no corner but its ends (measured above), and its edges'
  // pixel steps make corners all along it, in a row along the baseline when the lamps
  // run along it, where each matches many.
  cv::Mat strips(radiance.size(), CV_8U, cv::Scalar(0));
  // Bright blobs: connected regions well above the median luminance.
  if (median > 0) {
    cv::Mat bright = (y > median * kBrightBlobContrast) & inner;
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(bright, labels, stats, centroids, 8, CV_32S);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(bright, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    for (int label = 1; label < n; ++label) {
      if (stats.at<int>(label, cv::CC_STAT_AREA) < kBlobMinAreaPx) continue;
      // Radiance-weighted centroid: stable against the threshold's exact level.
      const cv::Rect box(stats.at<int>(label, cv::CC_STAT_LEFT), stats.at<int>(label, cv::CC_STAT_TOP),
                         stats.at<int>(label, cv::CC_STAT_WIDTH), stats.at<int>(label, cv::CC_STAT_HEIGHT));
      double sw = 0, sx = 0, sy = 0;
      for (int r = box.y; r < box.y + box.height; ++r) {
        for (int c = box.x; c < box.x + box.width; ++c) {
          if (labels.at<int>(r, c) != label) continue;
          const double w = y.at<float>(r, c);
          sw += w;
          sx += w * c;
          sy += w * r;
        }
      }
      if (sw > 0) {
        Feature f{{sx / sw, sy / sw}, FeatureKind::kBlobCentroid, label};
        describe(log_y, f);
        features.push_back(f);
      }
    }
    for (const auto& contour : contours) {
      if (cv::contourArea(contour) < kBlobCornerMinAreaPx) continue;
      const int label = labels.at<int>(contour.front());
      const cv::Rect box(stats.at<int>(label, cv::CC_STAT_LEFT), stats.at<int>(label, cv::CC_STAT_TOP),
                         stats.at<int>(label, cv::CC_STAT_WIDTH), stats.at<int>(label, cv::CC_STAT_HEIGHT));
      const StripCorners strip = strip_lamp_corners(y, labels, inner, label, box, contour);
      if (strip.strip) {
        for (const auto& c : strip.corners) {
          Feature f{c, FeatureKind::kBlobCorner, label};
          describe(log_y, f);
          features.push_back(f);
        }
        strips(box).setTo(255, labels(box) == label);
        continue;
      }
      std::vector<cv::Point> polygon;
      cv::approxPolyDP(contour, polygon, kBlobPolygonEpsilonRel * cv::arcLength(contour, true), true);
      if (polygon.size() < 3 || static_cast<int>(polygon.size()) > kBlobMaxCorners) continue;
      std::vector<cv::Point2f> corners(polygon.begin(), polygon.end());
      // Refined on the linear luminance: a pixel straddling the outline averages the
      // radiance, so the linear edge is symmetric about the true one while the log's
      // steepest step leans into the dark side by a share of a pixel that depends on
      // where the edge falls, different in the two views.
      cv::cornerSubPix(y, corners, subpix_window, {-1, -1}, subpix);
      for (const auto& c : corners) {
        Feature f{{c.x, c.y}, FeatureKind::kBlobCorner, label};
        describe(log_y, f);
        features.push_back(f);
      }
    }
  }

  // Tomasi–Kanade corners of the log-radiance.
  // A new image: `inner` may be the caller's search mask, kept across calls.
  cv::Mat corner_mask;
  if (cv::countNonZero(strips) > 0) {
    cv::dilate(strips, strips, cv::getStructuringElement(cv::MORPH_RECT, {2 * kStripClearancePx + 1, 2 * kStripClearancePx + 1}));
    cv::bitwise_and(inner, ~strips, corner_mask);
  } else {
    corner_mask = inner;
  }
  std::vector<cv::Point2f> corners;
  cv::goodFeaturesToTrack(log_y, corners, options.feature_count, options.feature_quality,
                          options.feature_min_distance_px, corner_mask, kCornerBlockSize, false);
  if (!corners.empty()) cv::cornerSubPix(log_y, corners, subpix_window, {-1, -1}, subpix);
  const double min_d2 = options.feature_min_distance_px * options.feature_min_distance_px;
  const std::size_t blob_count = features.size();
  for (const auto& c : corners) {
    const Eigen::Vector2d p(c.x, c.y);
    bool near_blob_corner = false;
    for (std::size_t i = 0; i < blob_count && !near_blob_corner; ++i) {
      near_blob_corner = features[i].kind == FeatureKind::kBlobCorner && (features[i].pixel - p).squaredNorm() < min_d2;
    }
    if (near_blob_corner) continue;
    Feature f{p, FeatureKind::kCorner};
    describe(log_y, f);
    features.push_back(f);
  }
  // cornerSubPix may walk a point onto a masked pixel: drop those.
  std::erase_if(features, [&](const Feature& f) {
    const int x = static_cast<int>(std::lround(f.pixel.x()));
    const int yy = static_cast<int>(std::lround(f.pixel.y()));
    return !(std::isfinite(f.pixel.x()) && std::isfinite(f.pixel.y())) || x < 0 || yy < 0 || x >= mask.cols ||
           yy >= mask.rows || mask.at<uchar>(yy, x) == 0;
  });
  return features;
}

}  // namespace omnilux
