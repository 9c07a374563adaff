#include "sim/lighting.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <numbers>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/log.h"
#include "sim/random.h"

namespace omnilux {
namespace {

// Rays leave a surface this far along its normal, so they do not hit it again (single
// precision at a few metres is ~1e-6 m).
constexpr double kSurfaceOffset = 1e-4;

struct GatherSettings {
  int emitter_samples = 1;     // n: n × n per emitter
  int hemisphere_samples = 0;  // n: n × n directions; 0: no indirect light
};

Eigen::Vector3d any_perpendicular(const Eigen::Vector3d& n) {
  const Eigen::Vector3d a = std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return n.cross(a).normalized();
}

// The reflected radiance seen along a ray that hit `hit` (front faces only).
Eigen::Vector3d reflected_along(const std::vector<Panel>& panels, const TraceRay& ray, const RayHit& hit) {
  if (!hit.hit()) return Eigen::Vector3d::Zero();
  const Panel& panel = panels[hit.geometry_id];
  if (ray.direction.cast<double>().dot(panel.normal()) >= 0) return Eigen::Vector3d::Zero();  // its back
  const Eigen::Vector2d uv = panel_uv(static_cast<int>(hit.primitive_id), hit.u, hit.v);
  return panel.reflected(uv.x(), uv.y()).cast<double>();
}

class Gatherer {
 public:
  Gatherer(const std::vector<Panel>& panels, const EmbreeScene& geometry) : panels_(panels), geometry_(geometry) {
    for (std::size_t i = 0; i < panels.size(); ++i) {
      if (panels[i].emits()) emitters_.push_back(static_cast<int>(i));
    }
  }

  struct Irradiance {
    Eigen::Vector3d direct = Eigen::Vector3d::Zero();
    Eigen::Vector3d indirect = Eigen::Vector3d::Zero();
  };

  // E at p (normal n); `self` is the gathering panel (skipped as an emitter), or -1.
  Irradiance gather(const Eigen::Vector3d& p, const Eigen::Vector3d& n, int self, const GatherSettings& s,
                         const sim::RandomStream& rng, std::size_t& rays) const {
    Irradiance e;
    const Eigen::Vector3d start = p + kSurfaceOffset * n;
    std::uint64_t draw = 0;
    std::vector<TraceRay> shadow;
    std::vector<Eigen::Vector3d> weight;
    for (int index : emitters_) {
      if (index == self) continue;
      const Panel& em = panels_[index];
      const Eigen::Vector3d ne = em.normal();
      // Nothing to gain when p is behind the emitter or the emitter behind p's horizon.
      if (ne.dot(p - em.origin) <= 0) continue;
      bool any_in_front = false;
      for (double cu : {0.0, 1.0}) {
        for (double cv : {0.0, 1.0}) any_in_front = any_in_front || n.dot(em.point(cu, cv) - p) > 0;
      }
      if (!any_in_front) continue;
      const int k = s.emitter_samples;
      static const std::vector<Eigen::Vector4d> kWhole = {Eigen::Vector4d(0, 0, 1, 1)};
      for (const Eigen::Vector4d& rect : em.emitting_rects.empty() ? kWhole : em.emitting_rects) {
        const double du = rect[2] - rect[0], dv = rect[3] - rect[1];
        const double area_per_sample = em.area() * du * dv / (k * k);
        for (int a = 0; a < k; ++a) {
          for (int b = 0; b < k; ++b) {
            const double su = rect[0] + du * (a + rng.uniform(draw++)) / k;
            const double sv = rect[1] + dv * (b + rng.uniform(draw++)) / k;
            const Eigen::Vector3d le = em.emitted(su, sv).cast<double>();
            if (le.maxCoeff() <= 0) continue;
            const Eigen::Vector3d d = em.point(su, sv) - start;
            const double dist2 = d.squaredNorm();
            if (!(dist2 > 0)) continue;
            const double dist = std::sqrt(dist2);
            const Eigen::Vector3d w = d / dist;
            const double cos_p = n.dot(w), cos_e = -ne.dot(w);
            if (cos_p <= 0 || cos_e <= 0) continue;
            TraceRay r;
            r.origin = start.cast<float>();
            r.direction = w.cast<float>();
            r.t_far = static_cast<float>(dist * (1 - 1e-5) - kSurfaceOffset);
            shadow.push_back(r);
            weight.push_back(le * (cos_p * cos_e * area_per_sample / dist2));
          }
        }
      }
    }
    if (!shadow.empty()) {
      std::vector<std::uint8_t> blocked(shadow.size());
      geometry_.occluded(shadow, blocked);
      rays += shadow.size();
      for (std::size_t i = 0; i < shadow.size(); ++i) {
        if (!blocked[i]) e.direct += weight[i];
      }
    }
    if (s.hemisphere_samples > 0) {
      const int k = s.hemisphere_samples;
      const Eigen::Vector3d t1 = any_perpendicular(n), t2 = n.cross(t1);
      std::vector<TraceRay> dirs;
      dirs.reserve(static_cast<std::size_t>(k) * k);
      for (int a = 0; a < k; ++a) {
        for (int b = 0; b < k; ++b) {
          // Cosine-weighted (Malley): a stratified point on the disc lifted to the hemisphere.
          const double x1 = (a + rng.uniform(draw++)) / k, x2 = (b + rng.uniform(draw++)) / k;
          const double r = std::sqrt(x1), phi = 2 * std::numbers::pi * x2;
          const Eigen::Vector3d w = r * std::cos(phi) * t1 + r * std::sin(phi) * t2 + std::sqrt(1 - x1) * n;
          TraceRay ray;
          ray.origin = start.cast<float>();
          ray.direction = w.cast<float>();
          dirs.push_back(ray);
        }
      }
      std::vector<RayHit> hits(dirs.size());
      geometry_.intersect(dirs, hits);
      rays += dirs.size();
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (std::size_t i = 0; i < dirs.size(); ++i) sum += reflected_along(panels_, dirs[i], hits[i]);
      // E = ∫ L cos dω, and cosine-weighted directions have pdf cos/π.
      e.indirect = sum * (std::numbers::pi / static_cast<double>(dirs.size()));
    }
    return e;
  }

 private:
  const std::vector<Panel>& panels_;
  const EmbreeScene& geometry_;
  std::vector<int> emitters_;
};

double cell_size(const Panel& panel, const LightingOptions& o) {
  return panel.role == PanelRole::kTableTop || panel.role == PanelRole::kOnTable ? o.table_cell_m : o.cell_m;
}

// The lightmap of a panel: cells of about `cell` metres along each edge.
cv::Mat empty_lightmap(const Panel& p, double cell) {
  const int cols = std::max(1, static_cast<int>(std::ceil(p.edge_u.norm() / cell)));
  const int rows = std::max(1, static_cast<int>(std::ceil(p.edge_v.norm() / cell)));
  return cv::Mat(rows, cols, CV_32FC3, cv::Scalar::all(0));
}

cv::Vec3f to_bgr(const Eigen::Vector3d& rgb) {
  return cv::Vec3f(static_cast<float>(rgb.z()), static_cast<float>(rgb.y()), static_cast<float>(rgb.x()));
}

// Standard deviation, in cells, of the low-pass filter on the indirect light: enough to
// take the Monte Carlo grain below what a corner detector responds to, far less than
// the distance over which indirect light changes.
constexpr double kIndirectBlurCells = 1.0;

// A panel's irradiance: the direct light plus the low-pass filtered indirect light.
cv::Mat lightmap(const cv::Mat& direct, const cv::Mat& indirect) {
  cv::Mat smooth;
  cv::GaussianBlur(indirect, smooth, cv::Size(5, 5), kIndirectBlurCells, kIndirectBlurCells, cv::BORDER_REPLICATE);
  return direct + smooth;
}

struct Cell {
  int panel;
  int col;
  int row;
};

}  // namespace

BakeStats bake_lighting(std::vector<Panel>& panels, const EmbreeScene& geometry, const LightingOptions& options,
                        std::uint64_t seed) {
  const auto t0 = std::chrono::steady_clock::now();
  BakeStats stats;
  // Direct and indirect light per cell, apart: the indirect part is smooth in truth but
  // noisy as estimated, so it is low-pass filtered before the two are added.
  std::vector<cv::Mat> direct(panels.size()), indirect(panels.size());
  std::vector<Cell> all_cells, table_cells;
  for (std::size_t i = 0; i < panels.size(); ++i) {
    Panel& p = panels[i];
    p.irradiance.release();
    if (!p.reflects()) continue;
    direct[i] = empty_lightmap(p, cell_size(p, options));
    indirect[i] = direct[i].clone();
    const bool on_table = p.role == PanelRole::kTableTop || p.role == PanelRole::kOnTable;
    for (int r = 0; r < direct[i].rows; ++r) {
      for (int c = 0; c < direct[i].cols; ++c) {
        all_cells.push_back({static_cast<int>(i), c, r});
        if (on_table) table_cells.push_back({static_cast<int>(i), c, r});
      }
    }
  }
  stats.cells = all_cells.size();
  std::atomic<std::size_t> ray_count{0};

  auto run_pass = [&](const std::vector<Cell>& cells, int pass, const GatherSettings& settings) {
    const Gatherer gatherer(panels, geometry);
    cv::parallel_for_(cv::Range(0, static_cast<int>(cells.size())), [&](const cv::Range& range) {
      std::size_t rays = 0;
      for (int k = range.start; k < range.end; ++k) {
        const Cell& cell = cells[k];
        const Panel& p = panels[cell.panel];
        const cv::Mat& shape = direct[cell.panel];
        const double u = (cell.col + 0.5) / shape.cols, v = 1.0 - (cell.row + 0.5) / shape.rows;
        const sim::RandomStream rng(
            sim::hash(sim::hash(seed, 0xB0AC), sim::hash(pass, cell.panel), cell.row * 65536ull + cell.col));
        const auto e = gatherer.gather(p.point(u, v), p.normal(), cell.panel, settings, rng, rays);
        direct[cell.panel].at<cv::Vec3f>(cell.row, cell.col) = to_bgr(e.direct);
        indirect[cell.panel].at<cv::Vec3f>(cell.row, cell.col) = to_bgr(e.indirect);
      }
      ray_count += rays;
    });
    // The pass reads the previous lightmaps throughout; publish only when it is done.
    std::vector<bool> touched(panels.size(), false);
    for (const Cell& cell : cells) touched[cell.panel] = true;
    for (std::size_t i = 0; i < panels.size(); ++i) {
      if (touched[i]) panels[i].irradiance = lightmap(direct[i], indirect[i]);
    }
  };

  for (int pass = 1; pass <= options.bounces; ++pass) {
    run_pass(all_cells, pass, {options.emitter_samples, pass > 1 ? options.hemisphere_samples : 0});
  }
  run_pass(table_cells, options.bounces + 1, {options.emitter_samples, options.table_hemisphere_samples});

  stats.rays = ray_count.load();
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  module_logger("sim")->debug("light bake: {} cells, {} rays, {:.2f} s", stats.cells, stats.rays, stats.seconds);
  return stats;
}

Eigen::Vector3d gather_irradiance(const std::vector<Panel>& panels, const EmbreeScene& geometry,
                                  const Eigen::Vector3d& point, const Eigen::Vector3d& n,
                                  const LightingOptions& options, std::uint64_t seed) {
  std::size_t rays = 0;
  const auto e = Gatherer(panels, geometry)
                     .gather(point, n.normalized(), -1, {options.emitter_samples, options.table_hemisphere_samples},
                             sim::RandomStream(seed), rays);
  return e.direct + e.indirect;
}

cv::Mat gather_lightmap(const std::vector<Panel>& panels, const EmbreeScene& geometry, const Panel& panel,
                        const LightingOptions& options, std::uint64_t seed) {
  cv::Mat direct = empty_lightmap(panel, options.table_cell_m);
  cv::Mat indirect = direct.clone();
  const Gatherer gatherer(panels, geometry);
  const Eigen::Vector3d n = panel.normal();
  cv::parallel_for_(cv::Range(0, direct.rows), [&](const cv::Range& rows) {
    std::size_t rays = 0;
    for (int r = rows.start; r < rows.end; ++r) {
      for (int c = 0; c < direct.cols; ++c) {
        const double u = (c + 0.5) / direct.cols, v = 1.0 - (r + 0.5) / direct.rows;
        const sim::RandomStream rng(sim::hash(sim::hash(seed, 0xCA4D), r * 65536ull + c));
        const auto e = gatherer.gather(panel.point(u, v), n, -1,
                                       {options.emitter_samples, options.table_hemisphere_samples}, rng, rays);
        direct.at<cv::Vec3f>(r, c) = to_bgr(e.direct);
        indirect.at<cv::Vec3f>(r, c) = to_bgr(e.indirect);
      }
    }
  });
  return lightmap(direct, indirect);
}

}  // namespace omnilux
