#include "render/layer_renderer.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>
#include <optional>
#include <system_error>
#include <thread>
#include <vector>

#include "core/error.h"
#include "core/log.h"
#include "render/light_transfer.h"
#include "render/map_radiance_field.h"
#include "render/relight.h"

namespace omnilux {

Eigen::Vector3d shadow_ratio(const Eigen::Vector3d& e1, const Eigen::Vector3d& blocked, double floor) {
  Eigen::Vector3d r;
  for (int c = 0; c < 3; ++c) r[c] = e1[c] > floor ? std::clamp(1.0 - blocked[c] / e1[c], 0.0, 1.0) : 1.0;
  return r;
}

namespace {

// Runs fn(row) for every row, rows handed out one at a time to `threads` threads; a
// stop requested on `stop` hands out no more rows and throws kCancelled. A row that
// throws stops the others, and its exception is rethrown here once every thread has
// joined. A thread the system cannot start leaves its rows to the others.
template <class Fn>
void parallel_rows(int rows, int threads, const std::stop_token& stop, Fn&& fn) {
  std::atomic<int> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr first_error;
  std::mutex error_mutex;
  auto work = [&] {
    try {
      for (int r = next++; r < rows && !stop.stop_requested() && !failed.load(); r = next++) fn(r);
    } catch (...) {
      const std::lock_guard lock(error_mutex);
      if (!first_error) first_error = std::current_exception();
      failed = true;
    }
  };
  std::vector<std::thread> pool;
  const int wanted = std::min(threads, rows);
  for (int t = 1; t < wanted; ++t) {
    try {
      pool.emplace_back(work);
    } catch (const std::system_error&) {
      break;
    }
  }
  work();
  for (auto& t : pool) t.join();
  if (first_error) std::rethrow_exception(first_error);
  if (stop.stop_requested()) throw Error(ErrorCode::kCancelled, "the render was cancelled");
}

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Where the viewport ray meets the table (z = 0), if it points down at it.
std::optional<Eigen::Vector3d> table_point(const Ray& ray) {
  if (ray.direction.z() >= 0) return std::nullopt;
  const double t = -ray.origin.z() / ray.direction.z();
  if (!(t > 0)) return std::nullopt;
  return ray.at(t);
}

// What one thread counts over a row.
struct RowWork {
  std::size_t rays = 0, objects = 0, edges = 0;
  RenderPartStats object_part, table_part;
};

// One render of the layers: its passes share the image, the objects' ids, the E1 grid,
// the counts and, with a transfer, its rows by image row.
class LayerPass {
 public:
  LayerPass(const LayerLighting& integrator, const ObjectScene& objects, const TsaiCamera& viewport,
            const RenderOptions& options, const cv::Rect& shaded, const std::stop_token& stop, LightTransfer* transfer)
      : integrator_(integrator),
        objects_(objects),
        viewport_(viewport),
        options_(options),
        width_(viewport.intrinsics.width),
        height_(viewport.intrinsics.height),
        threads_(options.threads > 0 ? options.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()))),
        shaded_(shaded),
        stop_(stop),
        transfer_(transfer),
        components_(integrator.basis() ? integrator.basis()->size() : 0),
        layers_(Layers::empty({width_, height_})),
        id_(height_, width_, CV_32SC1),
        e1_grid_(width_, height_, e1_grid_step(width_)),
        n_edge_(static_cast<int>(std::ceil(std::sqrt(static_cast<double>(options.edge_samples))))) {}

  // Pass 1: what the centre ray of each pixel hits.
  void classify() {
    parallel_rows(height_, threads_, stop_, [&](int y) {
      const auto t0 = Clock::now();
      int* row = id_.ptr<int>(y);
      for (int x = 0; x < width_; ++x) {
        const Ray ray = viewport_.ray_through_pixel({x, y});
        const auto hit = objects_.intersect(ray);
        row[x] = hit ? static_cast<int>(hit->object) : (ray.direction.z() < 0 ? -1 : -2);
      }
      add_part(&RenderStats::classify,
               {static_cast<std::size_t>(width_), static_cast<std::size_t>(width_), seconds_since(t0)});
    });
  }

  // E1 on a coarse grid over the table (normal +z), for the shadow ratio: the grid nodes
  // around the shaded region (bilinear interpolation reads the cell's four corners).
  void trace_e1_grid() {
    const int step = e1_grid_.step, gw = e1_grid_.width, gh = e1_grid_.height;
    if (transfer_) {
      // With a transfer: each image row's (or grid row's) transfer rows, joined in order.
      e1_rows_.resize(static_cast<std::size_t>(gh));
      object_rows_.resize(static_cast<std::size_t>(height_));
      blocked_rows_.resize(static_cast<std::size_t>(height_));
      transfer_->size = {width_, height_};
      transfer_->e1_shape = E1Grid(width_, height_, step);
      transfer_->e1_shape.values.clear();
    }
    const int gx_begin = shaded_.x / step, gx_end = std::min(gw, (shaded_.x + shaded_.width) / step + 2);
    const int gy_begin = shaded_.y / step, gy_end = std::min(gh, (shaded_.y + shaded_.height) / step + 2);
    parallel_rows(std::max(0, gy_end - gy_begin), threads_, stop_, [&](int row) {
      const auto t0 = Clock::now();
      const int gy = gy_begin + row;
      std::size_t local = 0, nodes = 0;
      thread_local LightSplit split;
      for (int gx = gx_begin; gx < gx_end; ++gx) {
        const Ray ray = viewport_.ray_through_pixel({gx * step, gy * step});
        if (auto p = table_point(ray)) {
          if (transfer_) split.reset(components_);
          e1_grid_.at_node(gx, gy) =
              integrator_.table_irradiance(*p, Eigen::Vector3d::UnitZ(), &local, transfer_ ? &split : nullptr);
          if (transfer_) e1_rows_[static_cast<std::size_t>(gy)].append(static_cast<std::uint32_t>(gy * gw + gx), split, 1.0);
          ++nodes;
        }
      }
      rays_ += local;
      add_part(&RenderStats::e1_grid, {local, nodes, seconds_since(t0)});
    });
    e1_floor_ = kMinRelativeE1 * e1_grid_.max_coeff();
  }

  // Pass 2: shade. 2a, the coarsest lattice (render/light_transfer.h), shaded; 2b, each
  // finer lattice: the mean of a pixel's coarser neighbours where those agree and are
  // whole pixels of what the pixel sees, else shaded.
  void shade_lattices() {
    const int step = options_.lattice ? kLatticeStep : 1;
    const int lattice_y0 = first_on(shaded_.y, step), lattice_x0 = first_on(shaded_.x, step);
    const int lattice_rows = std::max(0, (shaded_.y + shaded_.height - lattice_y0 + step - 1) / step);
    parallel_rows(lattice_rows, threads_, stop_, [&](int row) {
      const int y = lattice_y0 + step * row;
      RowWork work;
      for (int x = lattice_x0; x < shaded_.x + shaded_.width; x += step) shade_pixel(x, y, work);
      finish_row(work);
    });
    if (transfer_) transfer_->lattice_mean = cv::Mat::zeros(height_, width_, CV_8UC1);
    for (int h = step / 2; h >= 1; h /= 2) {
      const int y0 = first_on(shaded_.y, h), x0 = first_on(shaded_.x, h);
      const int rows_h = std::max(0, (shaded_.y + shaded_.height - y0 + h - 1) / h);
      parallel_rows(rows_h, threads_, stop_, [&](int row) {
        const int y = y0 + h * row;
        RowWork work;
        for (int x = x0; x < shaded_.x + shaded_.width; x += h) {
          if (x % (2 * h) == 0 && y % (2 * h) == 0) continue;  // on the coarser lattice
          if (lattice_mean(x, y, h)) {
            if (id_.at<int>(y, x) >= 0) ++work.objects;
            ++interpolated_;
            continue;
          }
          shade_pixel(x, y, work);
        }
        finish_row(work);
      });
    }
  }

  // The layers, the transfer's rows joined in order, and the counts.
  Layers finish(RenderStats* stats, Clock::time_point start) {
    layers_.update_bounds();
    if (transfer_) {
      transfer_->coverage = layers_.coverage.clone();
      transfer_->objects = {};
      transfer_->blocked = {};
      transfer_->e1 = {};
      for (const TransferRows& r : object_rows_) transfer_->objects.append(r);
      for (const TransferRows& r : blocked_rows_) transfer_->blocked.append(r);
      for (const TransferRows& r : e1_rows_) transfer_->e1.append(r);
    }
    RenderStats& parts = parts_;
    parts.rays = rays_.load();
    parts.object_pixels = object_pixels_.load();
    parts.edge_pixels = edge_pixels_.load();
    parts.lattice_mean_pixels = interpolated_.load();
    parts.seconds = seconds_since(start);
    if (stats) *stats = parts;
    module_logger("render")->info(
        "layers {}x{}: {} object pixels, {} edge pixels resampled, {} from their lattice neighbours, {} rays, {:.2f} s; "
        "CPU s / k samples / M rays: classify {:.2f}, E1 grid {:.2f} / {} / {:.1f}, objects {:.2f} / {} / {:.1f}, table "
        "{:.2f} / {} / {:.1f}",
        width_, height_, parts.object_pixels, parts.edge_pixels, parts.lattice_mean_pixels, parts.rays, parts.seconds,
        parts.classify.cpu_seconds, parts.e1_grid.cpu_seconds, parts.e1_grid.samples / 1000, parts.e1_grid.rays * 1e-6,
        parts.objects.cpu_seconds, parts.objects.samples / 1000, parts.objects.rays * 1e-6, parts.table.cpu_seconds,
        parts.table.samples / 1000, parts.table.rays * 1e-6);
    return std::move(layers_);
  }

 private:
  static int first_on(int from, int h) { return (from + h - 1) / h * h; }

  // Per part, summed over the threads under a lock once per row.
  void add_part(RenderPartStats RenderStats::*part, const RenderPartStats& local) {
    const std::lock_guard lock(parts_mutex_);
    RenderPartStats& p = parts_.*part;
    p.rays += local.rays;
    p.samples += local.samples;
    p.cpu_seconds += local.cpu_seconds;
  }

  void finish_row(const RowWork& work) {
    rays_ += work.rays;
    object_pixels_ += work.objects;
    edge_pixels_ += work.edges;
    add_part(&RenderStats::objects, work.object_part);
    add_part(&RenderStats::table, work.table_part);
  }

  bool is_edge(int x, int y) const {
    const int centre_id = id_.at<int>(y, x);
    for (const auto& [dx, dy] : {std::pair{-1, 0}, std::pair{1, 0}, std::pair{0, -1}, std::pair{0, 1}}) {
      const int nx = x + dx, ny = y + dy;
      if (nx >= 0 && ny >= 0 && nx < width_ && ny < height_ && id_.at<int>(ny, nx) != centre_id) return true;
    }
    return false;
  }

  // The samples of a pixel: its centre, or an n × n stratified grid on edges
  // (n² >= edge_samples).
  void shade_pixel(int x, int y, RowWork& work) {
    thread_local LightSplit object_split, table_split;
    LightSplit* object_out = transfer_ ? &object_split : nullptr;
    LightSplit* table_out = transfer_ ? &table_split : nullptr;
    const int centre_id = id_.at<int>(y, x);
    const bool edge = is_edge(x, y);
    if (centre_id == -2 && !edge) return;  // above the horizon, nothing to do
    const int n = edge && n_edge_ > 1 ? n_edge_ : 1;
    if (edge && n > 1) ++work.edges;
    const auto t0 = Clock::now();
    std::size_t& local_rays = work.rays;
    const std::size_t rays_before = local_rays;
    std::size_t object_rays = 0;
    if (transfer_) object_split.reset(components_);
    const std::size_t first_sample_row = transfer_ ? blocked_rows_[static_cast<std::size_t>(y)].rows() : 0;
    Eigen::Vector3d radiance_sum = Eigen::Vector3d::Zero(), ratio_sum = Eigen::Vector3d::Zero();
    int hits = 0, table_samples = 0;
    for (int sy = 0; sy < n; ++sy) {
      for (int sx = 0; sx < n; ++sx) {
        const Eigen::Vector2d pixel = n == 1 ? Eigen::Vector2d(x, y)
                                             : Eigen::Vector2d(x - 0.5 + (sx + 0.5) / n, y - 0.5 + (sy + 0.5) / n);
        const Ray ray = viewport_.ray_through_pixel(pixel);
        if (auto hit = objects_.intersect(ray)) {
          const std::size_t before = local_rays;
          radiance_sum += integrator_.shade(*hit, -ray.direction, &local_rays, object_out);
          object_rays += local_rays - before;
          ++hits;
        } else if (auto p = table_point(ray)) {
          if (transfer_) table_split.reset(components_);
          const Eigen::Vector3d blocked =
              integrator_.blocked_irradiance(*p, Eigen::Vector3d::UnitZ(), &local_rays, table_out);
          const Eigen::Vector3d e1 = e1_grid_.at(pixel.x(), pixel.y());
          // Each sample's own row: the ratio of the sample's sums is what is averaged.
          // A sample whose blocked part is below kMinTransferRatio of its E1 keeps no
          // row (its ratio relights to 1): most of the table sees the objects as a
          // speck, and its rows would be most of the transfer.
          if (transfer_ && !table_split.touched().empty() && blocked.maxCoeff() > kMinTransferRatio * e1.maxCoeff()) {
            TransferRows& rows = blocked_rows_[static_cast<std::size_t>(y)];
            rows.append(static_cast<std::uint32_t>(y * width_ + x), table_split, 1.0);
            rows.sample_at.emplace_back(static_cast<float>(pixel.x()), static_cast<float>(pixel.y()));
            rows.sample_weight.push_back(1.0f);
          }
          ratio_sum += shadow_ratio(e1, blocked, e1_floor_);
          ++table_samples;
        }
      }
    }
    // A pixel's time goes to the part that traced most of its rays.
    const std::size_t pixel_rays = local_rays - rays_before;
    RenderPartStats& part = 2 * object_rays >= pixel_rays && hits > 0 ? work.object_part : work.table_part;
    part.cpu_seconds += seconds_since(t0);
    ++part.samples;
    work.object_part.rays += object_rays;
    work.table_part.rays += pixel_rays - object_rays;
    const int total = n * n;
    if (hits > 0) {
      const Eigen::Vector3d r = radiance_sum / hits;
      layers_.object_radiance.at<cv::Vec3f>(y, x) =
          cv::Vec3f(static_cast<float>(r.z()), static_cast<float>(r.y()), static_cast<float>(r.x()));
      layers_.coverage.at<float>(y, x) = static_cast<float>(hits) / static_cast<float>(total);
      ++work.objects;
      if (transfer_) {
        object_rows_[static_cast<std::size_t>(y)].append(static_cast<std::uint32_t>(y * width_ + x), object_split, hits);
      }
    }
    if (table_samples > 0) {
      const Eigen::Vector3d s = ratio_sum / table_samples;
      layers_.shadow_ratio.at<cv::Vec3f>(y, x) =
          cv::Vec3f(static_cast<float>(s.z()), static_cast<float>(s.y()), static_cast<float>(s.x()));
      if (transfer_) {
        TransferRows& rows = blocked_rows_[static_cast<std::size_t>(y)];
        for (std::size_t r = first_sample_row; r < rows.rows(); ++r) rows.sample_weight[r] = 1.0f / table_samples;
      }
    }
  }

  // Pixel (x, y) of the lattice of step h as the mean of its coarser neighbours, when
  // they agree (within kLatticeRatioSpread on the table, kLatticeRadianceSpread on an
  // object) and are whole pixels of what it sees; false when it is to be shaded.
  bool lattice_mean(int x, int y, int h) {
    const int centre_id = id_.at<int>(y, x);
    if (centre_id == -2 || is_edge(x, y)) return false;
    std::array<std::pair<int, int>, 4> at;
    const int count = lattice_neighbours(x, y, h, at);
    for (int k = 0; k < count; ++k) {
      const auto [nx, ny] = at[static_cast<std::size_t>(k)];
      if (!shaded_.contains({nx, ny}) || id_.at<int>(ny, nx) != centre_id || is_edge(nx, ny)) return false;
    }
    cv::Mat& plane = centre_id >= 0 ? layers_.object_radiance : layers_.shadow_ratio;
    cv::Vec3f low = plane.at<cv::Vec3f>(at[0].second, at[0].first), high = low, sum(0, 0, 0);
    for (int k = 0; k < count; ++k) {
      const cv::Vec3f v = plane.at<cv::Vec3f>(at[static_cast<std::size_t>(k)].second, at[static_cast<std::size_t>(k)].first);
      for (int c = 0; c < 3; ++c) low[c] = std::min(low[c], v[c]), high[c] = std::max(high[c], v[c]);
      sum += v;
    }
    const float spread = centre_id >= 0 ? static_cast<float>(kLatticeRadianceSpread) * std::max({high[0], high[1], high[2]})
                                        : static_cast<float>(kLatticeRatioSpread);
    for (int c = 0; c < 3; ++c) {
      if (!(high[c] - low[c] <= spread)) return false;
    }
    plane.at<cv::Vec3f>(y, x) = sum / static_cast<float>(count);
    if (centre_id >= 0) layers_.coverage.at<float>(y, x) = 1.0f;
    if (transfer_) transfer_->lattice_mean.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(h);
    return true;
  }

  const LayerLighting& integrator_;
  const ObjectScene& objects_;
  const TsaiCamera& viewport_;
  const RenderOptions& options_;
  const int width_, height_;
  const int threads_;
  const cv::Rect shaded_;
  const std::stop_token& stop_;
  LightTransfer* transfer_;
  const std::size_t components_;
  Layers layers_;
  cv::Mat id_;  // per pixel: the object its centre ray hits, -1 the table side, -2 above the horizon
  E1Grid e1_grid_;
  double e1_floor_ = 0;
  const int n_edge_;
  std::vector<TransferRows> e1_rows_, object_rows_, blocked_rows_;  // with a transfer
  std::atomic<std::size_t> rays_{0}, object_pixels_{0}, edge_pixels_{0}, interpolated_{0};
  RenderStats parts_;
  std::mutex parts_mutex_;
};

}  // namespace

Layers render_layers(const LayerLighting& integrator, const ObjectScene& objects, const TsaiCamera& viewport,
                     const RenderOptions& options, RenderStats* stats, const std::optional<cv::Rect>& region,
                     const std::stop_token& stop, LightTransfer* transfer) {
  const auto start = Clock::now();
  const int width = viewport.intrinsics.width, height = viewport.intrinsics.height;
  if (width <= 0 || height <= 0) {
    throw Error(ErrorCode::kInvalidArgument, "render_layers: the viewport camera has no image size");
  }
  if (transfer && !integrator.basis()) {
    throw Error(ErrorCode::kInternal, "render_layers: a transfer needs a lighting with a basis");
  }
  const cv::Rect shaded = region ? (*region & cv::Rect(0, 0, width, height)) : cv::Rect(0, 0, width, height);
  LayerPass pass(integrator, objects, viewport, options, shaded, stop, transfer);
  pass.classify();
  pass.trace_e1_grid();
  pass.shade_lattices();
  return pass.finish(stats, start);
}

ViewportRender render_viewport(const RadianceMap& map, const TsaiCamera& viewport,
                               std::vector<VirtualObject> objects, const RenderOptions& options,
                               const std::optional<TablePatch>& table, const std::stop_token& stop) {
  const Problems problems = options.validate();
  if (!problems.empty()) {
    throw Error(ErrorCode::kInvalidArgument, "render_viewport: render." + problems.front().field + ": " +
                                                 problems.front().message);
  }
  const auto start = std::chrono::steady_clock::now();
  const MapRadianceField field(map, table);
  const ObjectScene scene(std::move(objects));
  ViewportRender out;
  out.choice = choose_methods(field, scene, options);
  std::shared_ptr<LightTransfer> transfer;
  std::shared_ptr<const LightBasis> basis;
  if (options.relight && !scene.empty()) {
    transfer = std::make_shared<LightTransfer>();
    basis = measure_light_for_transfer(*transfer, field, scene);
    if (!basis) transfer.reset();
  }
  const LightIntegrator integrator(field, scene, out.choice.dome_frequency, out.choice.methods, basis.get());
  const double setup = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  out.layers = render_layers(integrator, scene, viewport, options, &out.stats, std::nullopt, stop, transfer.get());
  out.stats.setup_seconds = setup;
  module_logger("render")->info("render set up in {:.2f} s (the field, the method choice, the basis, each object's view)",
                                setup);
  if (transfer) {
    module_logger("render")->info("light transfer kept: {} components ({} bright), {} object and {} table rows, {:.1f} MB",
                                  basis->size(), basis->bright_count(), transfer->objects.rows(), transfer->blocked.rows(),
                                  transfer->bytes() / 1e6);
  }
  out.transfer = std::move(transfer);
  return out;
}

}  // namespace omnilux
