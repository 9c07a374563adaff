#include "sim/image_renderer.h"

#include <vector>

#include <opencv2/core.hpp>

#include "core/error.h"
#include "sim/random.h"

namespace omnilux {

cv::Mat render_radiance(const SimScene& scene, const PixelRayFunction& ray_of, const RadianceRenderOptions& o) {
  if (o.width <= 0 || o.height <= 0 || o.supersampling <= 0) {
    throw Error(ErrorCode::kInvalidArgument, "render_radiance: the size and the supersampling must be positive");
  }
  const int n = o.supersampling;
  const int per_pixel = n * n;
  cv::Mat image(o.height, o.width, CV_32FC3, cv::Scalar::all(0));
  cv::parallel_for_(cv::Range(0, o.height), [&](const cv::Range& rows) {
    std::vector<TraceRay> rays;
    std::vector<int> pixel_of;
    std::vector<Eigen::Vector3f> radiance;
    for (int y = rows.start; y < rows.end; ++y) {
      const sim::RandomStream rng(sim::hash(o.seed, 0x5EED, static_cast<std::uint64_t>(y)));
      rays.clear();
      pixel_of.clear();
      for (int x = 0; x < o.width; ++x) {
        for (int s = 0; s < per_pixel; ++s) {
          const std::uint64_t draw = 2 * (static_cast<std::uint64_t>(x) * per_pixel + s);
          const double px = x - 0.5 + (s % n + rng.uniform(draw)) / n;
          const double py = y - 0.5 + (s / n + rng.uniform(draw + 1)) / n;
          if (const std::optional<Ray> ray = ray_of(Eigen::Vector2d(px, py))) {
            rays.push_back(TraceRay::from(*ray));
            pixel_of.push_back(x);
          }
        }
      }
      radiance.resize(rays.size());
      scene.trace(rays, radiance, o.board, /*coherent=*/true);
      std::vector<Eigen::Vector3d> sum(o.width, Eigen::Vector3d::Zero());
      for (std::size_t i = 0; i < rays.size(); ++i) sum[pixel_of[i]] += radiance[i].cast<double>();
      cv::Vec3f* row = image.ptr<cv::Vec3f>(y);
      for (int x = 0; x < o.width; ++x) {
        const Eigen::Vector3d mean = sum[x] / per_pixel;
        row[x] = cv::Vec3f(static_cast<float>(mean.z()), static_cast<float>(mean.y()), static_cast<float>(mean.x()));
      }
    }
  });
  return image;
}

}  // namespace omnilux
