#include "pipeline/map/strip_lamp.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <tuple>
#include <utility>

#include <Eigen/Eigenvalues>
#include <ceres/tiny_solver.h>
#include <ceres/tiny_solver_autodiff_function.h>

namespace omnilux {
namespace {

// The fit's window: from this many widths (at least kMinReachPx) inside the end to
// kWindowMarginPx beyond it and beside the strip, where the blur has died out.
constexpr double kReachWidths = 6.0;
constexpr double kMinReachPx = 8.0;
constexpr double kWindowMarginPx = 3.0;
// A pixel whose centre is farther than half its diagonal from an edge lies wholly on
// one side of it.
constexpr double kHalfDiagonal = 0.7072;
constexpr int kMaxIterations = 30;
// The start's end and width, off the pixel grid (see where they are used).
constexpr double kStartInsetPx = 0.27;
constexpr double kStartWidthFactor = 0.93;
// A fit is kept when its width is at least this, its skew below kMaxSkew (an end at
// more than 45° to the axis is no lamp end) and it stays within kMaxShiftPx of the start.
constexpr double kMinWidthPx = 0.5;
constexpr double kMaxSkew = 1.0;
constexpr double kMaxShiftPx = 3.0;
// ... and when its residuals' RMS is below this fraction of the diffuser's level over
// the background: the noise of a well-exposed merge is a percent or two, a renderer's
// 2 × 2 supersampling of the edges 4–7 %, a light beside the strip or a fit that went
// astray 30 % and more.
constexpr double kMaxResidualRms = 0.15;
// An end whose square fit is narrower than this (px) stays square: the lab's tubes at
// 512² (1.2–1.7 px) traded a free skew against the end's position; at 1024² a 2.5 px
// threshold squared ends whose skew moved their corners by half a pixel.
constexpr double kThinStripPx = 2.0;

double percentile(std::vector<float> v, double q) {
  if (v.empty()) return 0;
  const auto k = static_cast<std::ptrdiff_t>(q * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[static_cast<std::size_t>(k)];
}

// The end's model: the strip {|t| ≤ w/2, s ≤ k t} in the frame (s along the axis at
// angle φ, t across it) centred on the end's midpoint (cx, cy), reaching `far` back.
// Parameters: cx, cy, φ, w, k, background, level.
struct EndModel {
  static constexpr int kParams = 7;

  std::vector<Eigen::Vector2d> pixels;
  std::vector<double> values;
  double scale = 1;  // residuals in units of the starting level
  double far = 0;
  bool square_end = false;  // the end's skew held at 0 (x[4] unused)

  int NumResiduals() const { return static_cast<int>(pixels.size()); }

  template <class T>
  using Point = std::array<T, 2>;

  template <class T>
  static T cross(const Point<T>& a, const Point<T>& b, const Point<T>& p) {
    return (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
  }

  // Area of the unit pixel square at (px, py) inside the convex counter-clockwise quad
  // (Sutherland–Hodgman, then the shoelace formula).
  template <class T>
  static T clipped_area(const std::array<Point<T>, 4>& quad, double px, double py) {
    std::array<Point<T>, 12> poly, next;
    int n = 4;
    poly[0] = {T(px - 0.5), T(py - 0.5)};
    poly[1] = {T(px + 0.5), T(py - 0.5)};
    poly[2] = {T(px + 0.5), T(py + 0.5)};
    poly[3] = {T(px - 0.5), T(py + 0.5)};
    for (int e = 0; e < 4 && n > 0; ++e) {
      const Point<T>& a = quad[e];
      const Point<T>& b = quad[(e + 1) % 4];
      int m = 0;
      for (int i = 0; i < n; ++i) {
        const Point<T>& p = poly[i];
        const Point<T>& q = poly[(i + 1) % n];
        const T dp = cross(a, b, p), dq = cross(a, b, q);
        if (dp >= T(0)) next[m++] = p;
        if ((dp >= T(0)) != (dq >= T(0))) {
          const T f = dp / (dp - dq);
          next[m++] = {p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])};
        }
      }
      poly = next;
      n = m;
    }
    T area(0);
    for (int i = 0; i < n; ++i) {
      const Point<T>& p = poly[i];
      const Point<T>& q = poly[(i + 1) % n];
      area += p[0] * q[1] - q[0] * p[1];
    }
    return area / T(2);
  }

  template <class T>
  bool operator()(const T* x, T* residuals) const {
    using std::cos;
    using std::sin;
    const T ux = cos(x[2]), uy = sin(x[2]);
    const T vx = -uy, vy = ux;
    const T half = x[3] / T(2), k = square_end ? T(0) : x[4];
    // End corners at t = ±w/2 (s = k t), far corners `far` back along the axis.
    const auto at = [&](const T& s, const T& t) { return Point<T>{x[0] + s * ux + t * vx, x[1] + s * uy + t * vy}; };
    const std::array<Point<T>, 4> quad = {at(-k * half, -half), at(k * half, half), at(T(-far), half),
                                          at(T(-far), -half)};
    for (std::size_t i = 0; i < pixels.size(); ++i) {
      const double px = pixels[i].x(), py = pixels[i].y();
      // Wholly inside or outside: no clipping needed.
      bool inside = true, outside = false;
      for (int e = 0; e < 4 && !outside; ++e) {
        const Point<T>& a = quad[e];
        const Point<T>& b = quad[(e + 1) % 4];
        const double len = std::hypot(ceres_value(b[0] - a[0]), ceres_value(b[1] - a[1]));
        const double d = ceres_value(cross(a, b, Point<T>{T(px), T(py)})) / std::max(len, 1e-12);
        inside = inside && d > kHalfDiagonal;
        outside = d < -kHalfDiagonal;
      }
      const T area = outside ? T(0) : inside ? T(1) : clipped_area(quad, px, py);
      residuals[i] = (T(values[i]) - x[5] - x[6] * area) / T(scale);
    }
    return true;
  }

  static double ceres_value(double v) { return v; }
  template <class J>
  static double ceres_value(const J& v) {
    return v.a;
  }
};

}  // namespace

StripCorners strip_lamp_corners(const cv::Mat& luminance, const cv::Mat& labels, const cv::Mat& valid, int label,
                                const cv::Rect& box, const std::vector<cv::Point>& contour) {
  std::vector<Eigen::Vector2d> pixels;
  std::vector<float> values;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (int r = box.y; r < box.y + box.height; ++r) {
    for (int c = box.x; c < box.x + box.width; ++c) {
      if (labels.at<int>(r, c) != label) continue;
      pixels.emplace_back(c, r);
      values.push_back(luminance.at<float>(r, c));
      centroid += pixels.back();
    }
  }
  if (pixels.size() < 3 || contour.empty()) return {};
  centroid /= static_cast<double>(pixels.size());
  // The ends: the outline point farthest from the centroid, and the one farthest from it.
  const auto farthest = [&](const Eigen::Vector2d& from) {
    Eigen::Vector2d best = from;
    for (const auto& q : contour) {
      const Eigen::Vector2d p(q.x, q.y);
      if ((p - from).squaredNorm() > (best - from).squaredNorm()) best = p;
    }
    return best;
  };
  const Eigen::Vector2d end_a = farthest(centroid), end_b = farthest(end_a);
  const double length = (end_a - end_b).norm();
  const double width0 = static_cast<double>(pixels.size()) / std::max(length, 1.0);
  if (length < kStripMinAspect * width0 || width0 > kStripMaxWidthPx) return {};
  StripCorners out;
  out.strip = true;
  const double plateau = percentile(values, 0.75);  // most of a strip's pixels are wholly inside it

  const double reach = std::min(length / 2, std::max(kReachWidths * width0, kMinReachPx));
  for (const Eigen::Vector2d& end : {end_a, end_b}) {
    // The start: the principal axis of the blob's pixels near this end, pointing out.
    Eigen::Vector2d m = Eigen::Vector2d::Zero();
    int count = 0;
    for (const auto& p : pixels) {
      if ((p - end).norm() <= reach) m += p, ++count;
    }
    if (count < 3) continue;
    m /= count;
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (const auto& p : pixels) {
      if ((p - end).norm() <= reach) cov += (p - m) * (p - m).transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
    Eigen::Vector2d u = eig.eigenvectors().col(1);
    if ((end - m).dot(u) < 0) u = -u;
    const Eigen::Vector2d v(-u.y(), u.x());
    // The outline's last pixel centre is up to half a pixel inside the end. The start
    // keeps the model's edges off the pixel boundaries: an edge lying exactly on one has
    // a one-sided derivative, which the clipped areas give as zero, and an axis-aligned
    // strip would not move from there.
    const Eigen::Vector2d start = m + ((end - m).dot(u) + kStartInsetPx) * u;

    // The window, every pixel of it usable; other blobs' pixels left out.
    EndModel model;
    std::vector<float> background;
    bool cut = false;
    const double half_span = width0 / 2 + kWindowMarginPx;
    const double extent = reach + width0 + kWindowMarginPx;
    const int x0 = static_cast<int>(std::floor(start.x() - extent)), x1 = static_cast<int>(std::ceil(start.x() + extent));
    const int y0 = static_cast<int>(std::floor(start.y() - extent)), y1 = static_cast<int>(std::ceil(start.y() + extent));
    for (int r = y0; r <= y1; ++r) {
      for (int c = x0; c <= x1; ++c) {
        const Eigen::Vector2d p(c, r);
        const double s = (p - start).dot(u), t = (p - start).dot(v);
        if (s < -reach || s > width0 + kWindowMarginPx || std::abs(t) > half_span) continue;
        if (c < 0 || r < 0 || c >= luminance.cols || r >= luminance.rows || !valid.at<uchar>(r, c)) {
          cut = true;
          continue;
        }
        const int l = labels.at<int>(r, c);
        if (l != 0 && l != label) continue;
        model.pixels.push_back(p);
        model.values.push_back(luminance.at<float>(r, c));
        if (l == 0) background.push_back(luminance.at<float>(r, c));
      }
    }
    const double b0 = percentile(background, 0.5);
    if (cut || !(plateau > b0)) continue;
    model.scale = plateau - b0;
    model.far = reach + 2 * extent;

    using Params = Eigen::Matrix<double, EndModel::kParams, 1>;
    Params start_params;
    start_params << start.x(), start.y(), std::atan2(u.y(), u.x()), kStartWidthFactor * width0, 0.0, b0, plateau - b0;
    const auto fit = [&](bool square_end, Params x) {
      model.square_end = square_end;
      ceres::TinySolverAutoDiffFunction<EndModel, Eigen::Dynamic, EndModel::kParams> function(model);
      ceres::TinySolver<decltype(function)> solver;
      solver.options.max_num_iterations = kMaxIterations;
      const auto& summary = solver.Solve(function, &x);
      if (square_end) x[4] = 0;
      return std::pair{x, std::sqrt(2 * summary.final_cost / std::max(1, model.NumResiduals()))};
    };
    // Judged by where it ended (a fit that stopped early may still be good), and by how
    // well the model explains the window: an "end" that is an occluder's edge across the
    // strip, or another light next to it, leaves a large residual.
    const auto good = [&](const Params& x, double rms) {
      return x.allFinite() && x[3] >= kMinWidthPx && std::abs(x[4]) <= kMaxSkew &&
             (Eigen::Vector2d(x[0], x[1]) - start).norm() <= kMaxShiftPx && rms <= kMaxResidualRms;
    };
    // A strip under kThinStripPx wide hardly shows its end's skew (a corner moves by
    // skew × w / 2: 0.2 px for the fisheye's shear) and the fit trades it against the
    // end's position: its end is fitted square. The width that decides is the square
    // fit's (a wider end is then refitted with its skew free, from there): the blob's
    // pixels over its length count every partly covered pixel, 2.2–2.7 px for tubes
    // 1.2–1.7 px wide.
    auto [x, rms] = fit(true, start_params);
    if (good(x, rms) && x[3] >= kThinStripPx) std::tie(x, rms) = fit(false, x);
    if (!good(x, rms)) continue;
    const Eigen::Vector2d centre(x[0], x[1]);
    const double width = x[3], skew = x[4];
    const Eigen::Vector2d uf(std::cos(x[2]), std::sin(x[2])), vf(-uf.y(), uf.x());
    for (double t : {-width / 2, width / 2}) out.corners.push_back(centre + skew * t * uf + t * vf);
  }
  return out;
}

}  // namespace omnilux
