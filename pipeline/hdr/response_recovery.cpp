#include "pipeline/hdr/response_recovery.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>

#include <Eigen/Dense>

#include "core/error.h"
#include "core/log.h"
#include "pipeline/hdr/hdr_cfa.h"

namespace omnilux {
namespace {

// Candidate pixels examined for sampling: a regular grid of about this many, enough to
// find smooth pixels at every level without touching every pixel of every frame.
constexpr double kMaxCandidates = 40000;
// How far the key bins are refined to find `count` filled ones: 64 x as many as samples.
constexpr int kMaxBinRefinement = 64;
// Knots of the tabulated g: one per level for 8-bit data.
constexpr int kMaxKnots = 256;
// The largest fall of the solved g (ln units, i.e. about 10 %) over the well-exposed
// range that is taken for noise and removed; a larger one means the exposure times do
// not belong to the frames.
constexpr double kMaxMonotonicFall = 0.1;
// A sample whose residual exceeds this many times the median one, and the floor (ln
// units: 5 %, well above the noise of a clean bracket), does not fit the model.
constexpr double kOutlierFactor = 3.0;
constexpr double kOutlierFloor = 0.05;
// Knots count as well exposed for that check where the hat weight is at least this.
constexpr double kWellExposedWeight = 0.25;

const char* channel_label(int channels, int c) {
  static const char* colour[] = {"blue", "green", "red"};
  return channels == 3 ? colour[c] : "mono";
}

template <class T>
std::vector<cv::Point> select_samples_t(const std::vector<cv::Mat>& images, int channel, const SensorLevels& levels,
                                        int count) {
  const int rows = images[0].rows;
  const int cols = images[0].cols;
  const int nc = images[0].channels();
  const int border = rows >= 3 && cols >= 3 ? 1 : 0;
  const double area = double(rows - 2 * border) * (cols - 2 * border);
  const int step = std::max(1, static_cast<int>(std::floor(std::sqrt(area / kMaxCandidates))));

  struct Candidate {
    cv::Point p;
    double key;
    double gradient;
  };
  std::vector<Candidate> candidates;
  for (int y = border; y < rows - border; y += step) {
    for (int x = border; x < cols - border; x += step) {
      double key = 0;
      double gradient = 0;
      bool informative = false;
      for (const cv::Mat& image : images) {
        const double z = image.ptr<T>(y)[x * nc + channel];
        key += z;
        informative = informative || (z > levels.black_level && z < levels.saturation_level);
        for (int dy = -border; dy <= border; ++dy) {
          const T* row = image.ptr<T>(y + dy);
          for (int dx = -border; dx <= border; ++dx) {
            gradient = std::max(gradient, std::abs(double(row[(x + dx) * nc + channel]) - z));
          }
        }
      }
      if (informative) candidates.push_back({{x, y}, key, gradient});
    }
  }
  if (candidates.empty() || count <= 0) return {};

  const auto [lo, hi] = std::minmax_element(candidates.begin(), candidates.end(),
                                            [](const Candidate& a, const Candidate& b) { return a.key < b.key; });
  const double key_lo = lo->key;
  const double key_span = hi->key - key_lo;
  // Bins even in the key; refined until `count` of them hold candidates (keys cluster
  // where the scene has few distinct radiances), within reason.
  auto bin_of = [&](const Candidate& c, int bins) {
    return key_span > 0 ? std::min(bins - 1, static_cast<int>((c.key - key_lo) / key_span * bins)) : 0;
  };
  int bins = count;
  for (;;) {
    std::vector<char> used(bins, 0);
    for (const Candidate& c : candidates) used[bin_of(c, bins)] = 1;
    const int filled = static_cast<int>(std::count(used.begin(), used.end(), 1));
    if (filled >= count || bins >= kMaxBinRefinement * count) break;
    bins *= 2;
  }
  std::vector<std::vector<const Candidate*>> by_bin(bins);
  for (const Candidate& c : candidates) by_bin[bin_of(c, bins)].push_back(&c);
  std::vector<std::vector<const Candidate*>> filled;
  for (auto& bin : by_bin) {
    if (bin.empty()) continue;
    std::stable_sort(bin.begin(), bin.end(),
                     [](const Candidate* a, const Candidate* b) { return a->gradient < b->gradient; });
    filled.push_back(std::move(bin));
  }
  // Visit `count` bins spread evenly over the key first, then the others.
  const std::size_t nf = filled.size();
  std::vector<std::size_t> order;
  std::vector<char> taken(nf, 0);
  const std::size_t spread = std::min<std::size_t>(nf, count);
  for (std::size_t i = 0; i < spread; ++i) {
    const std::size_t b = spread == 1 ? 0 : (i * (nf - 1) + (spread - 1) / 2) / (spread - 1);
    if (!taken[b]) {
      taken[b] = 1;
      order.push_back(b);
    }
  }
  for (std::size_t b = 0; b < nf; ++b) {
    if (!taken[b]) order.push_back(b);
  }
  // The smoothest pixel of every bin first, then the second smoothest, ...
  std::vector<cv::Point> chosen;
  for (std::size_t round = 0; static_cast<int>(chosen.size()) < count; ++round) {
    bool any = false;
    for (std::size_t b : order) {
      if (round < filled[b].size() && static_cast<int>(chosen.size()) < count) {
        chosen.push_back(filled[b][round]->p);
        any = true;
      }
    }
    if (!any) break;
  }
  return chosen;
}

struct ChannelSolution {
  std::vector<double> g;
  std::vector<double> sample_residual;  // weighted RMS residual of each sample's rows
  double monotonic_fix = 0;
  double rms_residual = 0;
};

// Pool-adjacent-violators: the closest non-decreasing sequence in least squares.
void make_non_decreasing(std::vector<double>& g) {
  std::vector<double> value;
  std::vector<int> size;
  for (double v : g) {
    value.push_back(v);
    size.push_back(1);
    while (value.size() > 1 && value[value.size() - 2] > value.back()) {
      const std::size_t n = value.size();
      const double merged = (value[n - 2] * size[n - 2] + value[n - 1] * size[n - 1]) / (size[n - 2] + size[n - 1]);
      size[n - 2] += size[n - 1];
      value[n - 2] = merged;
      value.pop_back();
      size.pop_back();
    }
  }
  std::size_t k = 0;
  for (std::size_t b = 0; b < value.size(); ++b) {
    for (int i = 0; i < size[b]; ++i) g[k++] = value[b];
  }
}

// z[i][j]: sample i in frame j; samples with use[i] false are left out. Returns g at
// `knots` knots over [0, max_value].
ChannelSolution solve_channel(const std::vector<std::vector<double>>& z, const std::vector<char>& use,
                              const std::vector<double>& ln_dt, const SensorLevels& levels, int knots,
                              double lambda) {
  const int n = static_cast<int>(z.size());
  const double to_knot = double(knots - 1) / levels.max_value();
  Eigen::MatrixXd a_gg = Eigen::MatrixXd::Zero(knots, knots);
  Eigen::MatrixXd a_ge = Eigen::MatrixXd::Zero(knots, n);
  Eigen::VectorXd d = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd b_g = Eigen::VectorXd::Zero(knots);
  Eigen::VectorXd b_e = Eigen::VectorXd::Zero(n);

  // Row w·((1-t)·g_k + t·g_{k+1} - e_i) = w·ln Δt_j, accumulated into the normal equations.
  for (int i = 0; i < n; ++i) {
    if (!use[i]) continue;
    for (std::size_t j = 0; j < ln_dt.size(); ++j) {
      const double w = hat_weight(z[i][j], levels);
      if (w <= 0) continue;
      const double u = z[i][j] * to_knot;
      const int k = std::min(static_cast<int>(u), knots - 2);
      const double t = u - k;
      const double ck[2] = {w * (1 - t), w * t};
      const double ce = -w;
      const double rhs = w * ln_dt[j];
      for (int p = 0; p < 2; ++p) {
        for (int q = 0; q < 2; ++q) a_gg(k + p, k + q) += ck[p] * ck[q];
        a_ge(k + p, i) += ck[p] * ce;
        b_g(k + p) += ck[p] * rhs;
      }
      d(i) += ce * ce;
      b_e(i) += ce * rhs;
    }
  }
  // Smoothness λ·w·(g_{k-1} - 2 g_k + g_{k+1}) = 0. The floor keeps knots outside the
  // usable range (below a black level) determined: there g continues linearly.
  const double floor_weight = 1.0 / knots;
  for (int k = 1; k < knots - 1; ++k) {
    const double s = lambda * std::max(hat_weight(k / to_knot, levels), floor_weight);
    const double c[3] = {s, -2 * s, s};
    for (int p = 0; p < 3; ++p) {
      for (int q = 0; q < 3; ++q) a_gg(k - 1 + p, k - 1 + q) += c[p] * c[q];
    }
  }
  // Gauge: g(mid) = 0, interpolated between its knots.
  {
    const double u = levels.mid() * to_knot;
    const int k = std::min(static_cast<int>(u), knots - 2);
    const double t = u - k;
    const double c[2] = {1 - t, t};
    for (int p = 0; p < 2; ++p) {
      for (int q = 0; q < 2; ++q) a_gg(k + p, k + q) += c[p] * c[q];
    }
  }
  // Eliminate the pixels' log exposures: their block is diagonal (d > 0: every sample has
  // a well-exposed frame, which select_samples ensures; the guard keeps it so).
  Eigen::VectorXd d_inv(n);
  for (int i = 0; i < n; ++i) d_inv(i) = d(i) > 0 ? 1.0 / d(i) : 0.0;
  const Eigen::MatrixXd scaled = a_ge * d_inv.asDiagonal();
  const Eigen::MatrixXd schur = a_gg - scaled * a_ge.transpose();
  const Eigen::VectorXd rhs = b_g - scaled * b_e;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(schur);
  if (ldlt.info() != Eigen::Success) throw Error(ErrorCode::kInvalidInput, "the response system is singular");
  const Eigen::VectorXd g = ldlt.solve(rhs);
  if (!g.allFinite()) throw Error(ErrorCode::kInvalidInput, "the response system is singular");
  const Eigen::VectorXd e = d_inv.cwiseProduct(b_e - a_ge.transpose() * g);

  ChannelSolution out;
  out.g.assign(g.data(), g.data() + knots);
  out.sample_residual.assign(n, 0.0);
  double sum_sq = 0, sum_w = 0;
  for (int i = 0; i < n; ++i) {
    if (!use[i]) continue;
    double sample_sq = 0, sample_w = 0;
    for (std::size_t j = 0; j < ln_dt.size(); ++j) {
      const double w = hat_weight(z[i][j], levels);
      if (w <= 0) continue;
      const double u = z[i][j] * to_knot;
      const int k = std::min(static_cast<int>(u), knots - 2);
      const double t = u - k;
      const double r = (1 - t) * g(k) + t * g(k + 1) - e(i) - ln_dt[j];
      sample_sq += w * w * r * r;
      sample_w += w * w;
    }
    out.sample_residual[i] = sample_w > 0 ? std::sqrt(sample_sq / sample_w) : 0.0;
    sum_sq += sample_sq;
    sum_w += sample_w;
  }
  out.rms_residual = sum_w > 0 ? std::sqrt(sum_sq / sum_w) : 0.0;

  // Monotonicity: measured over the well-exposed knots, then enforced everywhere.
  double running_max = -std::numeric_limits<double>::infinity();
  for (int k = 0; k < knots; ++k) {
    running_max = std::max(running_max, out.g[k]);
    if (hat_weight(k / to_knot, levels) >= kWellExposedWeight) {
      out.monotonic_fix = std::max(out.monotonic_fix, running_max - out.g[k]);
    }
  }
  make_non_decreasing(out.g);
  // Re-anchor after the fix.
  const double u = levels.mid() * to_knot;
  const int k = std::min(static_cast<int>(u), knots - 2);
  const double t = u - k;
  const double anchor = (1 - t) * out.g[k] + t * out.g[k + 1];
  for (double& v : out.g) v -= anchor;
  return out;
}

}  // namespace

std::vector<cv::Point> select_samples(const std::vector<cv::Mat>& images, int channel, const SensorLevels& levels,
                                      int count) {
  if (images.empty()) return {};
  return images[0].depth() == CV_8U ? select_samples_t<std::uint8_t>(images, channel, levels, count)
                                    : select_samples_t<std::uint16_t>(images, channel, levels, count);
}

ResponseCurve recover_response(const std::vector<BracketFrame>& frames, const HdrOptions& options,
                               RecoveryReport* report) {
  const std::vector<BracketFrame> sorted = sorted_bracket(frames);
  if (sorted.front().exposure_us == sorted.back().exposure_us) {
    throw Error(ErrorCode::kInvalidInput,
                sorted.size() == 1
                    ? "response recovery needs at least two exposures (have one): use response = \"linear\" or \"file\""
                    : "response recovery needs at least two different exposures (all are " +
                          std::to_string(sorted.front().exposure_us) + " µs)");
  }
  const SensorLevels levels = resolve_levels(options, container_bits(sorted[0].image));
  const bool raw = options.cfa != CfaPattern::kNone;
  if (raw && sorted[0].image.channels() != 1) {
    throw Error(ErrorCode::kInvalidInput, "cfa is set but the frames have " +
                                              std::to_string(sorted[0].image.channels()) + " channels, not one");
  }

  std::vector<cv::Mat> images;
  std::vector<double> ln_dt;
  for (const BracketFrame& f : sorted) {
    images.push_back(raw ? cfa_half_size_bgr(f.image, options.cfa) : f.image);
    ln_dt.push_back(std::log(f.exposure_us * 1e-6));
  }
  const int channels = images[0].channels();
  const int knots = std::min(kMaxKnots, levels.max_value() + 1);
  // Debevec & Malik: N·(P - 1) samples must exceed the levels to determine; twice that.
  const int frames_count = static_cast<int>(images.size());
  const int count = std::max(options.samples, (2 * knots + frames_count - 2) / (frames_count - 1));

  std::vector<std::vector<double>> g(channels);
  RecoveryReport r;
  for (int c = 0; c < channels; ++c) {
    const std::vector<cv::Point> points = select_samples(images, c, levels, count);
    if (points.size() < 2) {
      throw Error(ErrorCode::kInvalidInput, std::string("no well-exposed pixels in the ") +
                                                channel_label(channels, c) +
                                                " channel of any frame: everything is black or saturated");
    }
    std::vector<std::vector<double>> z(points.size(), std::vector<double>(images.size()));
    for (std::size_t i = 0; i < points.size(); ++i) {
      for (std::size_t j = 0; j < images.size(); ++j) {
        const cv::Mat& im = images[j];
        z[i][j] = im.depth() == CV_8U ? double(im.ptr<std::uint8_t>(points[i].y)[points[i].x * channels + c])
                                      : double(im.ptr<std::uint16_t>(points[i].y)[points[i].x * channels + c]);
      }
    }
    // Least squares trusts every sample; a real bracket has some that break the model
    // (motion, flicker, blooming, hot pixels). Solve, drop the samples that disagree
    // with the curve far beyond the typical residual, solve again.
    std::vector<char> use(points.size(), 1);
    ChannelSolution s = solve_channel(z, use, ln_dt, levels, knots, options.lambda);
    std::vector<double> sorted_residual = s.sample_residual;
    std::nth_element(sorted_residual.begin(), sorted_residual.begin() + sorted_residual.size() / 2,
                     sorted_residual.end());
    const double limit =
        std::max(kOutlierFactor * sorted_residual[sorted_residual.size() / 2], kOutlierFloor);
    int dropped = 0;
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (s.sample_residual[i] > limit) {
        use[i] = 0;
        ++dropped;
      }
    }
    if (dropped > 0) s = solve_channel(z, use, ln_dt, levels, knots, options.lambda);
    if (s.monotonic_fix > kMaxMonotonicFall) {
      throw Error(ErrorCode::kInvalidInput,
                  std::string("the recovered response of the ") + channel_label(channels, c) +
                      " channel falls by " + std::to_string(s.monotonic_fix) +
                      " (ln units) where it is well exposed: the exposure times do not match the frames, the "
                      "frames hold no signal that grows with exposure, or the bracket is too noisy (try a "
                      "larger lambda)");
    }
    g[c] = std::move(s.g);
    r.samples = static_cast<int>(points.size());
    r.outliers.push_back(dropped);
    r.monotonic_fix.push_back(s.monotonic_fix);
    r.rms_residual.push_back(s.rms_residual);
  }
  module_logger("pipeline")->debug("response recovered from {} frames, {} samples per channel", frames_count,
                                   r.samples);
  if (report != nullptr) *report = std::move(r);
  return ResponseCurve::recovered(levels, std::move(g));
}

}  // namespace omnilux
