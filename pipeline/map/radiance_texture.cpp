#include "pipeline/map/radiance_texture.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include <Eigen/Dense>

namespace omnilux {
namespace {

// Barycentric sample points per triangle: the centroid and one towards each corner.
constexpr std::array<std::array<double, 3>, 4> kSamples = {{
    {1.0 / 3, 1.0 / 3, 1.0 / 3},
    {2.0 / 3, 1.0 / 6, 1.0 / 6},
    {1.0 / 6, 2.0 / 3, 1.0 / 6},
    {1.0 / 6, 1.0 / 6, 2.0 / 3},
}};
// Residual floor relative to the FEV1 median luminance: dark noise is no disagreement.
constexpr double kResidualFloorRelMedian = 0.01;

// Whether the pixel nearest `px` is set in `clipped` (empty: none is).
bool is_clipped(const cv::Mat& clipped, const std::optional<Eigen::Vector2d>& px) {
  if (clipped.empty() || !px) return false;
  const int x = static_cast<int>(std::lround(px->x())), y = static_cast<int>(std::lround(px->y()));
  return x >= 0 && y >= 0 && x < clipped.cols && y < clipped.rows && clipped.at<uchar>(y, x) != 0;
}

// The falloff check's samples: brighter than this many residual floors in both views
// (dark noise says nothing about the lens), at least kFalloffMinSamples of them.
constexpr double kFalloffMinLevel = 10;
constexpr std::size_t kFalloffMinSamples = 50;
// Samples farther than this many robust sigmas from the line are a wrong triangle's, not
// the lens's; a few passes settle the line.
constexpr double kFalloffOutlierSigmas = 3;
constexpr int kFalloffPasses = 3;

// log(Y1 / Y2) = b + Σ_{k=1..degree} a_k (θ1^{2k} − θ2^{2k}) by least squares, outliers
// trimmed: an intercept b takes a difference of exposure between the captures; the a_k
// are what a falloff model that does not fit the lens leaves (a lens falling off as
// exp(Σ a_k θ^{2k}) beyond the model gives them). Their standard errors from the
// residuals' spread. Empty when fewer than kFalloffMinSamples samples remain.
struct FalloffFit {
  std::vector<double> a, sigma;
  int samples = 0;
};

FalloffFit fit_falloff(const std::vector<FalloffSample>& samples, int degree) {
  const int unknowns = degree + 1;
  const auto row = [&](const FalloffSample& s) {
    Eigen::VectorXd r(unknowns);
    r[0] = 1;
    const double t1 = s.theta1 * s.theta1, t2 = s.theta2 * s.theta2;
    double p1 = 1, p2 = 1;
    for (int k = 1; k <= degree; ++k) {
      p1 *= t1, p2 *= t2;
      r[k] = p1 - p2;
    }
    return r;
  };
  FalloffFit fit;
  std::vector<char> keep(samples.size(), 1);
  for (int pass = 0; pass < kFalloffPasses; ++pass) {
    Eigen::MatrixXd ata = Eigen::MatrixXd::Zero(unknowns, unknowns);
    Eigen::VectorXd atb = Eigen::VectorXd::Zero(unknowns);
    std::size_t n = 0;
    for (std::size_t i = 0; i < samples.size(); ++i) {
      if (!keep[i]) continue;
      const Eigen::VectorXd r = row(samples[i]);
      ata += r * r.transpose();
      atb += r * samples[i].log_ratio;
      ++n;
    }
    // Too few left after trimming: the last pass's fit stands.
    if (n < kFalloffMinSamples) return fit;
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(ata);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0)) return fit;
    const Eigen::VectorXd x = ldlt.solve(atb);
    const Eigen::MatrixXd inverse = ldlt.solve(Eigen::MatrixXd::Identity(unknowns, unknowns));
    std::vector<double> residuals(samples.size());
    std::vector<double> kept_abs;
    double sum_sq = 0;
    for (std::size_t i = 0; i < samples.size(); ++i) {
      residuals[i] = samples[i].log_ratio - row(samples[i]).dot(x);
      if (keep[i]) kept_abs.push_back(std::abs(residuals[i])), sum_sq += residuals[i] * residuals[i];
    }
    const double variance = sum_sq / static_cast<double>(n - static_cast<std::size_t>(unknowns));
    fit.a.assign(x.data() + 1, x.data() + unknowns);
    fit.sigma.resize(static_cast<std::size_t>(degree));
    for (int k = 1; k <= degree; ++k) fit.sigma[k - 1] = std::sqrt(variance * inverse(k, k));
    fit.samples = static_cast<int>(n);
    std::nth_element(kept_abs.begin(), kept_abs.begin() + static_cast<std::ptrdiff_t>(kept_abs.size() / 2), kept_abs.end());
    const double robust_sigma = 1.4826 * kept_abs[kept_abs.size() / 2];
    for (std::size_t i = 0; i < samples.size(); ++i) {
      keep[i] = std::abs(residuals[i]) <= kFalloffOutlierSigmas * robust_sigma;
    }
  }
  return fit;
}

// The falloff check: the degree-1 fit, its slope and standard error into the stats.
void fit_falloff_slope(const std::vector<FalloffSample>& samples, MapBuildStats& stats) {
  const FalloffFit fit = fit_falloff(samples, 1);
  stats.falloff_slope = fit.a.empty() ? 0 : fit.a[0];
  stats.falloff_slope_sigma = fit.sigma.empty() ? 0 : fit.sigma[0];
}

// Per vertex, whether it is a lamp triangle's (TriangleSource::kLamp).
std::vector<char> lamp_vertices(const RadianceMap& map) {
  std::vector<char> lamp(map.vertices.size(), 0);
  for (std::size_t t = 0; t < map.triangles.size(); ++t) {
    if (map.triangle_source[t] != TriangleSource::kLamp) continue;
    for (int k = 0; k < 3; ++k) lamp[map.triangles[t][k]] = 1;
  }
  return lamp;
}

// Vertices FEV1 does not see: a band vertex (a wall below FEV1's horizon) takes the
// radiance FEV1 last saw in its column (RadianceMap::horizon_radiance); the others (the
// ground) and band vertices without one take the mean radiance of their seen
// neighbours, ring by ring. Left black, the band and the floor were what a mirror's
// lower rim sees, 3 to 7 times too dark against the lab's truth. Bright values (a window
// or a lamp at the mesh's edge, above kFillBrightFactor times the median) pass nothing
// on: the wall under a window is not a window.
void fill_unseen_vertices(RadianceMap& map, std::vector<char> seen) {
  // The room's level: a lamp's vertices (its own, many on a small image) are left out.
  const std::vector<char> lamp_vertex = lamp_vertices(map);
  std::vector<double> lum;
  for (std::size_t i = 0; i < seen.size(); ++i) {
    if (seen[i] && !lamp_vertex[i]) lum.push_back(luminance(map.vertex_radiance_rgb[i]));
  }
  if (lum.empty()) return;
  std::nth_element(lum.begin(), lum.begin() + static_cast<std::ptrdiff_t>(lum.size() / 2), lum.end());
  const double bright = kFillBrightFactor * lum[lum.size() / 2];
  std::vector<char> band(seen.size(), 0);
  for (std::size_t t = 0; t < map.triangles.size(); ++t) {
    if (map.triangle_source[t] != TriangleSource::kBand) continue;
    for (int k = 0; k < 3; ++k) band[map.triangles[t][k]] = 1;
  }
  for (std::size_t i = 0; i < seen.size(); ++i) {
    if (seen[i] || !band[i]) continue;
    const auto v = map.horizon_radiance(map.vertices[i]);
    if (v && luminance(*v) <= bright) {
      map.vertex_radiance_rgb[i] = *v;
      seen[i] = 1;
    }
  }
  std::vector<char> source(seen.size());
  for (std::size_t i = 0; i < seen.size(); ++i) {
    source[i] = seen[i] && luminance(map.vertex_radiance_rgb[i]) <= bright;
  }
  std::vector<std::vector<int>> neighbours(map.vertices.size());
  for (const auto& t : map.triangles) {
    for (int k = 0; k < 3; ++k) {
      neighbours[t[k]].push_back(t[(k + 1) % 3]);
      neighbours[t[k]].push_back(t[(k + 2) % 3]);
    }
  }
  std::vector<int> ring;
  do {
    ring.clear();
    for (std::size_t i = 0; i < seen.size(); ++i) {
      if (seen[i]) continue;
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      int n = 0;
      for (int j : neighbours[i]) {
        if (!source[j]) continue;
        sum += map.vertex_radiance_rgb[j];
        ++n;
      }
      if (n == 0) continue;
      map.vertex_radiance_rgb[i] = sum / static_cast<float>(n);
      ring.push_back(static_cast<int>(i));
    }
    for (int i : ring) seen[i] = source[i] = 1;  // after the ring: its values come only from the ring before
  } while (!ring.empty());
}

}  // namespace

void texture_and_confidence(const cv::Mat& fev2_radiance, const cv::Mat& fev2_mask, RadianceMap& map,
                            const cv::Mat& clipped1, const cv::Mat& clipped2, std::vector<FalloffSample>* samples) {
  map.vertex_radiance_rgb.assign(map.vertices.size(), Eigen::Vector3f::Zero());
  std::vector<char> seen(map.vertices.size(), 0);
  // A lamp's vertices are its own; the others show what lies around a lamp they are on.
  const std::vector<char> lamp_vertex = lamp_vertices(map);
  for (std::size_t i = 0; i < map.vertices.size(); ++i) {
    if (auto v = map.surface_radiance(map.vertices[i], lamp_vertex[i] ? TriangleSource::kLamp : TriangleSource::kStereo)) {
      map.vertex_radiance_rgb[i] = *v;
      seen[i] = 1;
    }
  }
  fill_unseen_vertices(map, seen);

  std::vector<double> lum;
  // The room's level, not the lamps': their vertices are many on a small image.
  for (std::size_t i = 0; i < map.vertex_radiance_rgb.size(); ++i) {
    const Eigen::Vector3f& v = map.vertex_radiance_rgb[i];
    if (!lamp_vertex[i] && v.maxCoeff() > 0) lum.push_back(luminance(v));
  }
  double floor = 0;
  if (!lum.empty()) {
    std::nth_element(lum.begin(), lum.begin() + static_cast<std::ptrdiff_t>(lum.size() / 2), lum.end());
    floor = kResidualFloorRelMedian * lum[lum.size() / 2];
  }
  constexpr double kAbsoluteFloor = 1e-12;  // an all-black map still divides safely
  floor = std::max(floor, kAbsoluteFloor);

  map.triangle_confidence.assign(map.triangles.size(), 0.0f);
  std::vector<FalloffSample> falloff;
  double sum = 0;
  int measured = 0;
  for (std::size_t t = 0; t < map.triangles.size(); ++t) {
    if (!map.fev2 || fev2_radiance.empty()) break;
    const auto& tri = map.triangles[t];
    double residual = 0;
    int n = 0;
    for (const auto& w : kSamples) {
      const Eigen::Vector3d p =
          w[0] * map.vertices[tri[0]] + w[1] * map.vertices[tri[1]] + w[2] * map.vertices[tri[2]];
      const auto l1 = map.surface_radiance(p, map.triangle_source[t]);
      const auto px2 = map.fev2->project_world(p);
      if (!l1 || !px2) continue;
      const auto l2 = sample_rgb(fev2_radiance, fev2_mask, *px2);
      if (!l2) continue;
      ++n;
      const auto px1 = map.fev1->project_world(p);
      if (is_clipped(clipped2, px2) || is_clipped(clipped1, px1)) {
        residual += kZeroConfidenceResidual;
        continue;
      }
      const double y1 = luminance(*l1);
      const double y2 = luminance(*l2);
      residual += std::abs(y1 - y2) / (std::max(y1, y2) + floor);
      // A lamp's pixels say nothing of the lens: FEV1 shows the lamp or what is behind it.
      if (map.triangle_source[t] == TriangleSource::kStereo && std::min(y1, y2) > kFalloffMinLevel * floor &&
          !map.lamp_at(p)) {
        constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
        const double theta1 = px1 ? map.fev1->theta_of_pixel(*px1).value_or(kNone) : kNone;
        const double theta2 = map.fev2->theta_of_pixel(*px2).value_or(kNone);
        if (std::isfinite(theta1) && std::isfinite(theta2)) {
          falloff.push_back({theta1, theta2, std::log(y1 / y2)});
        }
      }
    }
    if (n == 0) continue;
    residual /= n;
    const float confidence = static_cast<float>(std::clamp(1.0 - residual / kZeroConfidenceResidual, 0.0, 1.0));
    map.triangle_confidence[t] = confidence;
    if (map.triangle_source[t] == TriangleSource::kStereo) {
      sum += confidence;
      ++measured;
    }
  }
  map.stats.mean_confidence = measured > 0 ? sum / measured : 0;
  fit_falloff_slope(falloff, map.stats);
  if (samples) *samples = std::move(falloff);
}

FalloffCorrection fit_falloff_correction(const std::vector<FalloffSample>& samples, int degree) {
  const FalloffFit fit = fit_falloff(samples, degree);
  FalloffCorrection c;
  c.log_coefficients = fit.a;
  c.sigma = fit.sigma;
  c.samples = fit.samples;
  return c;
}

}  // namespace omnilux
