#include "render/layer_renderer.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>
#include <vector>

#include "core/error.h"
#include "core/log.h"
#include "render/map_radiance_field.h"

namespace omnilux {

Eigen::Vector3d shadow_ratio(const Eigen::Vector3d& e1, const Eigen::Vector3d& blocked, double floor) {
  Eigen::Vector3d r;
  for (int c = 0; c < 3; ++c) r[c] = e1[c] > floor ? std::clamp(1.0 - blocked[c] / e1[c], 0.0, 1.0) : 1.0;
  return r;
}

namespace {

// What the ray through a point of the image sees.
struct Sample {
  int object = -1;  // -1: no object
  Eigen::Vector3d radiance = Eigen::Vector3d::Zero();
  bool table = false;
  Eigen::Vector3d table_point = Eigen::Vector3d::Zero();
};

// Runs fn(row) for every row, rows handed out one at a time to `threads` threads; a
// stop requested on `stop` hands out no more rows and throws kCancelled.
template <class Fn>
void parallel_rows(int rows, int threads, const std::stop_token& stop, Fn&& fn) {
  std::atomic<int> next{0};
  auto work = [&] {
    for (int r = next++; r < rows && !stop.stop_requested(); r = next++) fn(r);
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  if (stop.stop_requested()) throw Error(ErrorCode::kCancelled, "the render was cancelled");
}

}  // namespace

Layers render_layers(const LayerLighting& integrator, const ObjectScene& objects, const TsaiCamera& viewport,
                     const RenderOptions& options, RenderStats* stats, const std::optional<cv::Rect>& region,
                     const std::stop_token& stop) {
  const auto start = std::chrono::steady_clock::now();
  const int width = viewport.intrinsics.width, height = viewport.intrinsics.height;
  if (width <= 0 || height <= 0) {
    throw Error(ErrorCode::kInvalidArgument, "render_layers: the viewport camera has no image size");
  }
  const int threads = options.threads > 0 ? options.threads : std::max(1u, std::thread::hardware_concurrency());
  const cv::Rect shaded = region ? (*region & cv::Rect(0, 0, width, height)) : cv::Rect(0, 0, width, height);
  Layers layers = Layers::empty({width, height});
  std::atomic<std::size_t> rays{0}, object_pixels{0}, edge_pixels{0};

  // Pass 1: what the centre ray of each pixel hits.
  cv::Mat id(height, width, CV_32SC1);
  parallel_rows(height, threads, stop, [&](int y) {
    int* row = id.ptr<int>(y);
    for (int x = 0; x < width; ++x) {
      const Ray ray = viewport.ray_through_pixel({x, y});
      const auto hit = objects.intersect(ray);
      row[x] = hit ? static_cast<int>(hit->object) : (ray.direction.z() < 0 ? -1 : -2);
    }
  });

  // E1 on a coarse grid over the table (normal +z), for the shadow ratio.
  const int gw = (width + kE1GridStep - 1) / kE1GridStep + 1, gh = (height + kE1GridStep - 1) / kE1GridStep + 1;
  std::vector<Eigen::Vector3d> e1_grid(static_cast<std::size_t>(gw) * gh, Eigen::Vector3d::Zero());
  auto table_point = [&](const Ray& ray) -> std::optional<Eigen::Vector3d> {
    if (ray.direction.z() >= 0) return std::nullopt;
    const double t = -ray.origin.z() / ray.direction.z();
    if (!(t > 0)) return std::nullopt;
    return ray.at(t);
  };
  // The grid nodes around the shaded region (bilinear interpolation reads the cell's
  // four corners).
  const int gx_begin = shaded.x / kE1GridStep, gx_end = std::min(gw, (shaded.x + shaded.width) / kE1GridStep + 2);
  const int gy_begin = shaded.y / kE1GridStep, gy_end = std::min(gh, (shaded.y + shaded.height) / kE1GridStep + 2);
  parallel_rows(std::max(0, gy_end - gy_begin), threads, stop, [&](int row) {
    const int gy = gy_begin + row;
    std::size_t local = 0;
    for (int gx = gx_begin; gx < gx_end; ++gx) {
      const Ray ray = viewport.ray_through_pixel({gx * kE1GridStep, gy * kE1GridStep});
      if (auto p = table_point(ray)) {
        e1_grid[static_cast<std::size_t>(gy) * gw + gx] = integrator.table_irradiance(*p, Eigen::Vector3d::UnitZ(), &local);
      }
    }
    rays += local;
  });
  double e1_max = 0;
  for (const auto& e : e1_grid) e1_max = std::max(e1_max, e.maxCoeff());
  const double e1_floor = kMinRelativeE1 * e1_max;
  // Returns a vector, not an Eigen expression of the corner temporaries.
  auto e1_at = [&](double x, double y) -> Eigen::Vector3d {
    const double fx = x / kE1GridStep, fy = y / kE1GridStep;
    const int x0 = std::clamp(static_cast<int>(fx), 0, gw - 2), y0 = std::clamp(static_cast<int>(fy), 0, gh - 2);
    const double ax = std::clamp(fx - x0, 0.0, 1.0), ay = std::clamp(fy - y0, 0.0, 1.0);
    auto g = [&](int i, int j) -> const Eigen::Vector3d& { return e1_grid[static_cast<std::size_t>(j) * gw + i]; };
    return (1 - ay) * ((1 - ax) * g(x0, y0) + ax * g(x0 + 1, y0)) + ay * ((1 - ax) * g(x0, y0 + 1) + ax * g(x0 + 1, y0 + 1));
  };

  // Pass 2: shade. The samples of a pixel: its centre, or an n × n stratified grid on
  // edges (n² >= edge_samples).
  const int n_edge = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(options.edge_samples))));
  parallel_rows(shaded.height, threads, stop, [&](int row) {
    const int y = shaded.y + row;
    std::size_t local_rays = 0, local_objects = 0, local_edges = 0;
    cv::Vec3f* radiance_row = layers.object_radiance.ptr<cv::Vec3f>(y);
    float* coverage_row = layers.coverage.ptr<float>(y);
    cv::Vec3f* ratio_row = layers.shadow_ratio.ptr<cv::Vec3f>(y);
    for (int x = shaded.x; x < shaded.x + shaded.width; ++x) {
      const int centre_id = id.at<int>(y, x);
      bool edge = false;
      for (const auto& [dx, dy] : {std::pair{-1, 0}, std::pair{1, 0}, std::pair{0, -1}, std::pair{0, 1}}) {
        const int nx = x + dx, ny = y + dy;
        if (nx >= 0 && ny >= 0 && nx < width && ny < height && id.at<int>(ny, nx) != centre_id) edge = true;
      }
      const bool any_object = centre_id >= 0 || edge;
      if (!any_object && centre_id == -2) continue;  // above the horizon, nothing to do
      const int n = edge && n_edge > 1 ? n_edge : 1;
      if (edge && n > 1) ++local_edges;
      Eigen::Vector3d radiance_sum = Eigen::Vector3d::Zero(), ratio_sum = Eigen::Vector3d::Zero();
      int hits = 0, table_samples = 0;
      for (int sy = 0; sy < n; ++sy) {
        for (int sx = 0; sx < n; ++sx) {
          const Eigen::Vector2d pixel = n == 1 ? Eigen::Vector2d(x, y)
                                               : Eigen::Vector2d(x - 0.5 + (sx + 0.5) / n, y - 0.5 + (sy + 0.5) / n);
          const Ray ray = viewport.ray_through_pixel(pixel);
          if (auto hit = objects.intersect(ray)) {
            radiance_sum += integrator.shade(*hit, -ray.direction, &local_rays);
            ++hits;
          } else if (auto p = table_point(ray)) {
            const Eigen::Vector3d blocked = integrator.blocked_irradiance(*p, Eigen::Vector3d::UnitZ(), &local_rays);
            ratio_sum += shadow_ratio(e1_at(pixel.x(), pixel.y()), blocked, e1_floor);
            ++table_samples;
          }
        }
      }
      const int total = n * n;
      if (hits > 0) {
        const Eigen::Vector3d r = radiance_sum / hits;
        radiance_row[x] = cv::Vec3f(static_cast<float>(r.z()), static_cast<float>(r.y()), static_cast<float>(r.x()));
        coverage_row[x] = static_cast<float>(hits) / static_cast<float>(total);
        ++local_objects;
      }
      if (table_samples > 0) {
        const Eigen::Vector3d s = ratio_sum / table_samples;
        ratio_row[x] = cv::Vec3f(static_cast<float>(s.z()), static_cast<float>(s.y()), static_cast<float>(s.x()));
      }
    }
    rays += local_rays;
    object_pixels += local_objects;
    edge_pixels += local_edges;
  });
  layers.update_bounds();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (stats) *stats = {rays.load(), object_pixels.load(), edge_pixels.load(), seconds};
  module_logger("render")->info("layers {}x{}: {} object pixels, {} edge pixels resampled, {} rays, {:.2f} s", width,
                                height, object_pixels.load(), edge_pixels.load(), rays.load(), seconds);
  return layers;
}

ViewportRender render_viewport(const RadianceMap& map, const TsaiCamera& viewport,
                               std::vector<VirtualObject> objects, const RenderOptions& options,
                               const std::optional<TablePatch>& table, const std::stop_token& stop) {
  const Problems problems = options.validate();
  if (!problems.empty()) {
    throw Error(ErrorCode::kInvalidArgument, "render_viewport: render." + problems.front().field + ": " +
                                                 problems.front().message);
  }
  const MapRadianceField field(map, table);
  const ObjectScene scene(std::move(objects));
  ViewportRender out;
  out.choice = choose_methods(field, scene, options);
  const LightIntegrator integrator(field, scene, out.choice.dome_frequency, out.choice.methods);
  out.layers = render_layers(integrator, scene, viewport, options, &out.stats, std::nullopt, stop);
  return out;
}

}  // namespace omnilux
