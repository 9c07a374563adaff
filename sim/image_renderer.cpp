#include "sim/image_renderer.h"

#include <algorithm>
#include <limits>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "sim/random.h"

namespace omnilux {
namespace {

// One row's rays: `n` × `n` stratified, jittered samples in each listed pixel, with the
// pixel each ray belongs to (its index in `xs`). `stream` keeps a pass's jitter apart
// from another's.
void stratified_rays(const PixelRayFunction& ray_of, int y, const std::vector<int>& xs, int n, std::uint64_t seed,
                     std::uint64_t stream, std::vector<TraceRay>& rays, std::vector<int>& owner) {
  const sim::RandomStream rng(sim::hash(seed, stream, static_cast<std::uint64_t>(y)));
  const int per_pixel = n * n;
  rays.clear();
  owner.clear();
  for (std::size_t i = 0; i < xs.size(); ++i) {
    const int x = xs[i];
    for (int s = 0; s < per_pixel; ++s) {
      const std::uint64_t draw = 2 * (static_cast<std::uint64_t>(x) * per_pixel + s);
      const double px = x - 0.5 + (s % n + rng.uniform(draw)) / n;
      const double py = y - 0.5 + (s / n + rng.uniform(draw + 1)) / n;
      if (const std::optional<Ray> ray = ray_of(Eigen::Vector2d(px, py))) {
        rays.push_back(TraceRay::from(*ray));
        owner.push_back(static_cast<int>(i));
      }
    }
  }
}

constexpr std::uint64_t kFirstPass = 0x5EED;
constexpr std::uint64_t kEdgePass = 0xED6E;

// A thread's buffers, reused from row to row.
struct RowScratch {
  std::vector<TraceRay> rays;
  std::vector<int> owner;
  std::vector<Eigen::Vector3f> radiance;
  std::vector<Eigen::Vector3d> sum;
  std::vector<int> count;
};

// The mean radiance of the listed pixels of row `y`, n × n samples each, into `row`;
// with `lo` and `hi` (may be null), the darkest and brightest sample's green per pixel,
// a ray-less sample counting as black.
void render_pixels(const SimScene& scene, const PixelRayFunction& ray_of, const RadianceRenderOptions& o, int y,
                   const std::vector<int>& xs, int n, std::uint64_t stream, cv::Vec3f* row, float* lo, float* hi,
                   RowScratch& scratch) {
  std::vector<TraceRay>& rays = scratch.rays;
  std::vector<int>& owner = scratch.owner;
  stratified_rays(ray_of, y, xs, n, o.seed, stream, rays, owner);
  std::vector<Eigen::Vector3f>& radiance = scratch.radiance;
  radiance.resize(rays.size());
  scene.trace(rays, radiance, o.board, /*coherent=*/true, o.held_board);
  std::vector<Eigen::Vector3d>& sum = scratch.sum;
  std::vector<int>& count = scratch.count;
  sum.assign(xs.size(), Eigen::Vector3d::Zero());
  count.assign(xs.size(), 0);
  if (lo) {
    for (int x : xs) lo[x] = std::numeric_limits<float>::infinity(), hi[x] = 0;
  }
  for (std::size_t i = 0; i < rays.size(); ++i) {
    sum[owner[i]] += radiance[i].cast<double>();
    ++count[owner[i]];
    if (lo) {
      const int x = xs[owner[i]];
      lo[x] = std::min(lo[x], radiance[i].y());
      hi[x] = std::max(hi[x], radiance[i].y());
    }
  }
  for (std::size_t i = 0; i < xs.size(); ++i) {
    const Eigen::Vector3d mean = sum[i] / (n * n);
    row[xs[i]] = cv::Vec3f(static_cast<float>(mean.z()), static_cast<float>(mean.y()), static_cast<float>(mean.x()));
    if (lo && count[i] < n * n) lo[xs[i]] = 0;
  }
}

}  // namespace

cv::Mat render_radiance(const SimScene& scene, const PixelRayFunction& ray_of, const RadianceRenderOptions& o) {
  if (o.width <= 0 || o.height <= 0 || o.supersampling <= 0) {
    throw Error(ErrorCode::kInvalidArgument, "render_radiance: the size and the supersampling must be positive");
  }
  const bool refine = o.edge_supersampling > o.supersampling;
  cv::Mat image(o.height, o.width, CV_32FC3, cv::Scalar::all(0));
  cv::Mat lo, hi;
  if (refine) lo.create(o.height, o.width, CV_32FC1), hi.create(o.height, o.width, CV_32FC1);
  std::vector<int> all(o.width);
  for (int x = 0; x < o.width; ++x) all[x] = x;
  cv::parallel_for_(cv::Range(0, o.height), [&](const cv::Range& rows) {
    RowScratch scratch;
    for (int y = rows.start; y < rows.end; ++y) {
      render_pixels(scene, ray_of, o, y, all, o.supersampling, kFirstPass, image.ptr<cv::Vec3f>(y),
                    refine ? lo.ptr<float>(y) : nullptr, refine ? hi.ptr<float>(y) : nullptr, scratch);
    }
  });
  if (!refine) return image;
  // An edge pixel whose first samples all fell on one side still has a neighbour whose
  // samples did not: the test spans each pixel's 3 × 3 neighbourhood.
  cv::Mat lo3, hi3;
  cv::erode(lo, lo3, cv::Mat());
  cv::dilate(hi, hi3, cv::Mat());
  cv::parallel_for_(cv::Range(0, o.height), [&](const cv::Range& rows) {
    RowScratch scratch;
    std::vector<int> edges;
    for (int y = rows.start; y < rows.end; ++y) {
      edges.clear();
      const float* l = lo3.ptr<float>(y);
      const float* h = hi3.ptr<float>(y);
      for (int x = 0; x < o.width; ++x) {
        if (h[x] > 0 && h[x] > o.edge_contrast * l[x]) edges.push_back(x);
      }
      if (!edges.empty()) {
        render_pixels(scene, ray_of, o, y, edges, o.edge_supersampling, kEdgePass, image.ptr<cv::Vec3f>(y), nullptr,
                      nullptr, scratch);
      }
    }
  });
  return image;
}

}  // namespace omnilux
