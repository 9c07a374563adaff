#include "render/reference_irradiance.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "core/error.h"
#include "render/light_integrator.h"

namespace omnilux {
namespace {

// Shirley and Chiu's concentric map of the square [0, 1]² onto the unit disc, lifted to
// the hemisphere about n: equal areas of the square are equal cosine-weighted solid
// angles, and (unlike Malley's polar grid, whose cells at the pole are thin wedges a
// strip lamp overhead slips between) a square cell stays nearly square on the sphere.
Eigen::Vector3d concentric(double u1, double u2, const Eigen::Vector3d& t1, const Eigen::Vector3d& t2,
                           const Eigen::Vector3d& n) {
  const double a = 2 * u1 - 1, b = 2 * u2 - 1;
  double r = 0, phi = 0;
  if (std::abs(a) > std::abs(b)) {
    r = a, phi = std::numbers::pi / 4 * (b / a);
  } else if (b != 0) {
    r = b, phi = std::numbers::pi / 2 - std::numbers::pi / 4 * (a / b);
  }
  const double x = r * std::cos(phi), y = r * std::sin(phi);
  return x * t1 + y * t2 + std::sqrt(std::max(0.0, 1 - x * x - y * y)) * n;
}

// A uniform number in [0, 1) from an index: a splitmix64 step, so that the jitter of a
// sample depends only on where it is (the sum is the same on every run and thread).
double jitter(std::uint64_t index) {
  std::uint64_t z = index + 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * 0x1.0p-53;
}

// The coarse samples' indices start here, apart from the refined ones'.
constexpr std::uint64_t kCoarseSamples = std::uint64_t{1} << 60;

}  // namespace

Eigen::Vector3d reference_irradiance(const RadianceField& field, const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                     const ReferenceIrradianceOptions& options, std::size_t* rays) {
  constexpr double kUnitTolerance = 1e-6;
  if (!n.allFinite() || std::abs(n.norm() - 1) > kUnitTolerance) {
    throw Error(ErrorCode::kInvalidArgument, "reference_irradiance: the normal must be a unit vector");
  }
  if (options.strata_per_side < 1 || options.refine_per_side < 1 || options.refine_margin < 0 ||
      !(options.bright_factor > 0)) {
    throw Error(ErrorCode::kInvalidArgument, "reference_irradiance: strata_per_side and refine_per_side must be at "
                                             "least 1, refine_margin at least 0, bright_factor positive");
  }
  const int cells = options.strata_per_side, sub = options.refine_per_side;
  const Eigen::Vector3d t1 = n.unitOrthogonal(), t2 = n.cross(t1);
  const Eigen::Vector3d origin = p + kRayOffsetM * n;

  // Traces the jittered k × k sub-grid of cell (i, j): their mean, and whether one of
  // them is brighter than `threshold`.
  struct CellSum {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    bool bright = false;
  };
  auto trace_cell = [&](int i, int j, int k, double threshold, std::vector<Ray>& batch, std::vector<FieldHit>& hits,
                        std::vector<Eigen::Vector3f>& radiance) {
    batch.clear();
    for (int a = 0; a < k; ++a) {
      for (int b = 0; b < k; ++b) {
        const std::uint64_t sample = ((static_cast<std::uint64_t>(i) * cells + j) * k + a) * k + b + (k == 1 ? kCoarseSamples : 0);
        const double u1 = (i + (a + jitter(2 * sample)) / k) / cells;
        const double u2 = (j + (b + jitter(2 * sample + 1)) / k) / cells;
        batch.push_back(Ray{origin, concentric(u1, u2, t1, t2, n)});
      }
    }
    hits.resize(batch.size());
    radiance.resize(batch.size());
    field.trace(batch, hits, radiance);
    CellSum out;
    for (const auto& l : radiance) {
      out.mean += l.cast<double>();
      out.bright = out.bright || l.maxCoeff() > threshold;
    }
    out.mean /= static_cast<double>(batch.size());
    return out;
  };
  // Traces the listed cells at k × k, in parallel.
  auto trace_cells = [&](const std::vector<int>& list, int k, double threshold) {
    std::vector<CellSum> out(list.size());
    cv::parallel_for_(cv::Range(0, static_cast<int>(list.size())), [&](const cv::Range& range) {
      std::vector<Ray> batch;
      std::vector<FieldHit> hits;
      std::vector<Eigen::Vector3f> radiance;
      for (int r = range.start; r < range.end; ++r) {
        out[r] = trace_cell(list[r] / cells, list[r] % cells, k, threshold, batch, hits, radiance);
      }
    });
    return out;
  };

  // The coarse grid: one sample per cell.
  std::vector<int> all(static_cast<std::size_t>(cells) * cells);
  for (std::size_t c = 0; c < all.size(); ++c) all[c] = static_cast<int>(c);
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<Eigen::Vector3d> value(all.size());
  {
    const std::vector<CellSum> coarse = trace_cells(all, 1, inf);
    for (std::size_t c = 0; c < all.size(); ++c) value[c] = coarse[c].mean;
  }
  std::size_t traced = value.size();
  double mean = 0;
  for (const auto& v : value) mean += v.maxCoeff();
  mean /= static_cast<double>(value.size());
  const double threshold = options.bright_factor * mean;

  // Refinement grows from the bright coarse cells: every cell within the margin of one,
  // then every neighbour of a refined cell that had a bright sample, until none is
  // left. A strip seen obliquely is narrower than a cell and most coarse samples along
  // it miss; the fine samples of one refined cell find it in the next, so one coarse hit
  // is enough to refine the whole strip.
  std::vector<std::uint8_t> refined(value.size(), 0);
  std::vector<int> wave;
  const auto add_around = [&](int cell, int margin) {
    const int i = cell / cells, j = cell % cells;
    for (int di = -margin; di <= margin; ++di) {
      for (int dj = -margin; dj <= margin; ++dj) {
        const int ni = i + di, nj = j + dj;
        if (ni < 0 || ni >= cells || nj < 0 || nj >= cells || refined[ni * cells + nj]) continue;
        refined[ni * cells + nj] = 1;
        wave.push_back(ni * cells + nj);
      }
    }
  };
  if (sub > 1) {
    for (int c = 0; c < static_cast<int>(value.size()); ++c) {
      if (value[c].maxCoeff() > threshold) add_around(c, options.refine_margin);
    }
  }
  while (!wave.empty()) {
    std::sort(wave.begin(), wave.end());  // the same order whatever found them first
    const std::vector<int> current = std::move(wave);
    wave.clear();
    const std::vector<CellSum> fine = trace_cells(current, sub, threshold);
    traced += current.size() * static_cast<std::size_t>(sub) * sub;
    for (std::size_t r = 0; r < current.size(); ++r) {
      value[current[r]] = fine[r].mean;
      if (fine[r].bright) add_around(current[r], 1);
    }
  }
  if (rays) *rays += traced;

  // Each cell carries π / cells² of the cosine-weighted hemisphere. Summed in a fixed
  // order, so that the result does not depend on the threads.
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& v : value) sum += v;
  return std::numbers::pi * sum / (static_cast<double>(cells) * cells);
}

}  // namespace omnilux
