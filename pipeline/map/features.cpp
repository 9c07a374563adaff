#include "pipeline/map/features.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "pipeline/map/strip_lamp.h"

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
// A bright blob's surroundings: the median over kBackgroundCells² cells of
// kBackgroundCellPx² pixels (5 × 8 px: a strip lamp's width and more), and at least
// this many times the image's median.
constexpr int kBackgroundCellPx = 8;
constexpr int kBackgroundCells = 5;
constexpr double kBrightBlobMinOverMedian = 3.0;
// A blob grows into the pixels connected to it above this fraction of the local rule's
// threshold (bright_thresholds): a lamp's own pixels are all near its radiance, the
// step to its surroundings steep.
constexpr double kBlobGrowFraction = 0.5;
// A polygon corner from its sides (corners_from_sides): contour points from
// kSideSkipPx (the corner's rounding by the pixel grid) to kSideFitPx from the vertex,
// at least kSideMinPoints of them on each side, sides at least kSideMinSine apart.
constexpr int kSideSkipPx = 2;
constexpr int kSideFitPx = 16;
constexpr int kSideMinPoints = 4;
constexpr double kSideMinSine = 0.2;
// Bright blobs are looked for in the mask eroded by this much (the rim's partly lit
// pixels), and their outline's corners kept this far inside that.
constexpr int kBlobMaskMarginPx = 1;
constexpr int kBlobEdgeClearancePx = 3;
// Per-pixel noise of the log-luminance above which corners are looked for on a smoothed
// copy (1 %: a merged bracket of a lit room, 0.5 % to 1 %, stays as it is), and the
// widest smoothing.
constexpr double kCornerLogNoise = 0.01;
constexpr double kMaxCornerBlurPx = 2.0;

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

// The noise of a log-luminance image, per pixel: from the median absolute difference of
// horizontal neighbours inside `mask` (texture and edges are few against smooth
// surfaces, and the median ignores them), as a standard deviation.
double log_noise(const cv::Mat& log_y, const cv::Mat& mask) {
  std::vector<float> d;
  d.reserve(static_cast<std::size_t>(log_y.total()));
  for (int r = 0; r < log_y.rows; ++r) {
    const auto* v = log_y.ptr<float>(r);
    const auto* m = mask.ptr<uchar>(r);
    for (int c = 0; c + 1 < log_y.cols; ++c) {
      if (m[c] && m[c + 1]) d.push_back(std::abs(v[c + 1] - v[c]));
    }
  }
  if (d.empty()) return 0;
  const auto mid = d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2);
  std::nth_element(d.begin(), mid, d.end());
  // MAD of a difference of two independent samples: σ·√2·0.6745.
  return *mid / (std::sqrt(2.0) * 0.6745);
}

// A noisy image (a dim room at the camera's longest exposure) makes corners of its
// noise, which then crowd out the room's and match nothing: it is smoothed until its
// noise is kCornerLogNoise (a Gaussian of σ px lowers white noise by 2√π σ), at most
// kMaxCornerBlurPx. A clean image is left as it is.
cv::Mat denoised_for_corners(cv::Mat log_y, const cv::Mat& mask) {
  const double noise = log_noise(log_y, mask);
  if (!(noise > kCornerLogNoise)) return log_y;
  const double sigma = std::min(kMaxCornerBlurPx, noise / (kCornerLogNoise * 2 * std::sqrt(std::numbers::pi)));
  cv::GaussianBlur(log_y, log_y, cv::Size(), sigma, sigma, cv::BORDER_REPLICATE);
  return log_y;
}

// The outline's corners where its sides meet: each side near a vertex of the simplified
// polygon fitted by a line through the contour's pixels (those between kSideSkipPx and
// kSideFitPx from the vertex, up to half the side), the two lines intersected. The
// polygon's own vertices sit on the contour up to the simplification's tolerance, a few
// pixels off on a long blob (a wall lamp at the horizon), further than the subpixel
// refinement reaches; a vertex whose sides are too short or too parallel keeps its place.
std::vector<cv::Point2f> corners_from_sides(const std::vector<cv::Point>& contour, const std::vector<cv::Point>& polygon) {
  const auto n = static_cast<int>(contour.size());
  std::vector<int> at;  // each vertex's index in the contour
  for (const cv::Point& v : polygon) {
    at.push_back(static_cast<int>(std::find(contour.begin(), contour.end(), v) - contour.begin()));
  }
  // A line through the contour points i0 .. i1 (inclusive, forwards, wrapping).
  const auto fit = [&](int i0, int count, cv::Vec4f& line) {
    if (count < kSideMinPoints) return false;
    std::vector<cv::Point2f> points;
    for (int k = 0; k < count; ++k) points.emplace_back(contour[static_cast<std::size_t>((i0 + k) % n)]);
    cv::fitLine(points, line, cv::DIST_L2, 0, 0.01, 0.01);
    return true;
  };
  std::vector<cv::Point2f> corners(polygon.begin(), polygon.end());
  const auto m = static_cast<int>(polygon.size());
  for (int v = 0; v < m; ++v) {
    const int prev = at[(v + m - 1) % m], here = at[v], next = at[(v + 1) % m];
    if (prev >= n || here >= n || next >= n) continue;
    const int before = (here - prev + n) % n, after = (next - here + n) % n;  // side lengths in contour points
    const int reach_before = std::min(kSideFitPx, before / 2), reach_after = std::min(kSideFitPx, after / 2);
    cv::Vec4f a, b;
    if (!fit((here - reach_before + n) % n, reach_before - kSideSkipPx, a)) continue;
    if (!fit((here + kSideSkipPx) % n, reach_after - kSideSkipPx, b)) continue;
    // p = pa + s·da = pb + t·db
    const double dax = a[0], day = a[1], dbx = b[0], dby = b[1];
    const double det = dax * (-dby) - day * (-dbx);
    if (std::abs(det) < kSideMinSine) continue;  // nearly parallel sides: no corner to meet at
    const double rx = b[2] - a[2], ry = b[3] - a[3];
    const double t_a = (rx * (-dby) - ry * (-dbx)) / det;
    const cv::Point2f meet(static_cast<float>(a[2] + t_a * dax), static_cast<float>(a[3] + t_a * day));
    // The sides' meeting point is near the vertex, or the fit went astray.
    if (cv::norm(meet - corners[static_cast<std::size_t>(v)]) <= kSideFitPx) corners[static_cast<std::size_t>(v)] = meet;
  }
  return corners;
}

// The luminance above which a pixel seeds a bright blob: kBrightBlobContrast times its
// surroundings (the median over a neighbourhood kBackgroundCellPx² cells wide, on a
// reduced image) or the image's median, whichever is less, or kBrightBlobLocalContrast
// times the surroundings, whichever is less again, and at least kBrightBlobMinOverMedian
// times the image's median (against the image's median alone, a daylit window that
// lights the room makes its lamps too dim to count); and the one above which a blob
// grows: kBlobGrowFraction of the local rule's.
struct BrightThresholds {
  cv::Mat seed;
  cv::Mat grow;
};
BrightThresholds bright_thresholds(const cv::Mat& y, float median) {
  cv::Mat small;
  cv::resize(y, small, cv::Size(std::max(1, y.cols / kBackgroundCellPx), std::max(1, y.rows / kBackgroundCellPx)), 0, 0,
             cv::INTER_AREA);
  cv::Mat background;
  cv::medianBlur(small, background, kBackgroundCells);
  cv::resize(background, background, y.size(), 0, 0, cv::INTER_LINEAR);
  BrightThresholds t;
  const cv::Mat local = background * kBrightBlobLocalContrast;
  t.grow = local * kBlobGrowFraction;
  cv::max(t.grow, median * kBrightBlobMinOverMedian, t.grow);
  cv::min(background, median, background);
  t.seed = background * kBrightBlobContrast;
  cv::min(t.seed, local, t.seed);
  cv::max(t.seed, median * kBrightBlobMinOverMedian, t.seed);
  return t;
}

// The pixels of bright blobs (CV_8UC1, 255): those above the seed threshold, grown into
// the pixels connected to them above the growth one (a hysteresis, as Canny's), so that
// a strip lamp whose surroundings brighten along it (towards a daylit window) is not
// cut short where they do. The growth is by the local rule alone: a lit wall around a
// window (seeded against the median) does not grow over the lamps beside it.
cv::Mat bright_pixels(const cv::Mat& y, float median) {
  const BrightThresholds t = bright_thresholds(y, median);
  const cv::Mat seed = y > t.seed;
  const cv::Mat low = (y > t.grow) | seed;
  cv::Mat labels;
  const int n = cv::connectedComponents(low, labels, 8, CV_32S);
  std::vector<std::uint8_t> seeded(static_cast<std::size_t>(n), 0);
  for (int r = 0; r < y.rows; ++r) {
    const auto* s = seed.ptr<std::uint8_t>(r);
    const auto* l = labels.ptr<int>(r);
    for (int c = 0; c < y.cols; ++c) {
      if (s[c]) seeded[static_cast<std::size_t>(l[c])] = 1;
    }
  }
  seeded[0] = 0;  // the background of `low`
  cv::Mat out(y.size(), CV_8U, cv::Scalar(0));
  for (int r = 0; r < y.rows; ++r) {
    const auto* l = labels.ptr<int>(r);
    auto* o = out.ptr<std::uint8_t>(r);
    for (int c = 0; c < y.cols; ++c) o[c] = seeded[static_cast<std::size_t>(l[c])] ? 255 : 0;
  }
  return out;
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
                                     const cv::Mat& search_mask, cv::Mat* blob_labels) {
  if (blob_labels) *blob_labels = cv::Mat::zeros(radiance.size(), CV_32SC1);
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
  const cv::Mat log_y = denoised_for_corners(log_of_luminance(y, mask, median), search_mask.empty() ? mask : search_mask);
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
    // Closer to the rim than corners: a lamp low on a wall is seen 85° or more off the
    // axis. Its outline's corners within kBlobEdgeClearancePx of the field's edge are where
    // the field cuts it, not its own.
    cv::Mat blob_field, clear_of_edge;
    cv::erode(mask, blob_field, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * kBlobMaskMarginPx + 1, 2 * kBlobMaskMarginPx + 1}));
    const int clear = kBlobMaskMarginPx + kBlobEdgeClearancePx;
    cv::erode(mask, clear_of_edge, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * clear + 1, 2 * clear + 1}));
    cv::Mat bright = bright_pixels(y, median) & blob_field;
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(bright, labels, stats, centroids, 8, CV_32S);
    if (blob_labels) *blob_labels = labels;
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
      const StripCorners strip = strip_lamp_corners(y, labels, blob_field, label, box, contour);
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
      std::vector<cv::Point2f> corners = corners_from_sides(contour, polygon);
      // Refined on the linear luminance: a pixel straddling the outline averages the
      // radiance, so the linear edge is symmetric about the true one while the log's
      // steepest step leans into the dark side by a share of a pixel that depends on
      // where the edge falls, different in the two views.
      cv::cornerSubPix(y, corners, subpix_window, {-1, -1}, subpix);
      for (std::size_t k = 0; k < corners.size(); ++k) {
        // A vertex of the outline where the field cuts it is none of the lamp's.
        if (!clear_of_edge.at<uchar>(polygon[k])) continue;
        const cv::Point2f& c = corners[k];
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
