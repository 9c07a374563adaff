#include "sim/synthetic/hdr_synthetic.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "pipeline/hdr/hdr_cfa.h"
#include "pipeline/hdr/response_curve.h"

namespace omnilux {
namespace {

double smoothstep(double u) { return u * u * (3 - 2 * u); }

SensorLevels levels_of(const SyntheticCamera& camera) {
  return {camera.bit_depth, camera.black_level, double(camera.max_value())};
}

}  // namespace

double SyntheticCamera::respond(double s) const {
  s = std::clamp(s, 0.0, 1.0);
  switch (response) {
    case SyntheticResponseKind::kGamma: return std::pow(s, 1 / gamma);
    case SyntheticResponseKind::kSCurve: {
      const double u = std::pow(s, 1 / gamma);
      return 0.6 * u + 0.4 * smoothstep(u);
    }
    case SyntheticResponseKind::kLinear: return s;
  }
  return s;
}

double SyntheticCamera::invert(double v) const {
  v = std::clamp(v, 0.0, 1.0);
  switch (response) {
    case SyntheticResponseKind::kGamma: return std::pow(v, gamma);
    case SyntheticResponseKind::kSCurve: {
      double lo = 0, hi = 1;  // respond() is increasing: bisect
      for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        (respond(mid) < v ? lo : hi) = mid;
      }
      return 0.5 * (lo + hi);
    }
    case SyntheticResponseKind::kLinear: return v;
  }
  return v;
}

double SyntheticCamera::relative_exposure(double z) const {
  const double range = max_value() - black_level;
  const double mid = 0.5 * (black_level + max_value());
  return invert((z - black_level) / range) / invert((mid - black_level) / range);
}

cv::Mat synthetic_radiance(int width, int height, double decades, double floor, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  cv::Mat field(height, width, CV_64FC1);
  struct Bump {
    double x, y, r, a;
  };
  std::vector<Bump> bumps(12);
  for (Bump& b : bumps) b = {uni(rng) * width, uni(rng) * height, (0.05 + 0.25 * uni(rng)) * width, uni(rng) - 0.3};
  for (int y = 0; y < height; ++y) {
    double* f = field.ptr<double>(y);
    for (int x = 0; x < width; ++x) {
      double v = 0.6 * double(x) / width;  // a gradient across the frame
      for (const Bump& b : bumps) {
        const double d2 = ((x - b.x) * (x - b.x) + (y - b.y) * (y - b.y)) / (b.r * b.r);
        v += b.a * std::exp(-d2);
      }
      f[x] = v;
    }
  }
  // Sharp-edged patches: the edges that sample selection must avoid.
  for (int i = 0; i < 10; ++i) {
    const int w = std::max(2, int((0.05 + 0.15 * uni(rng)) * width));
    const int h = std::max(2, int((0.05 + 0.15 * uni(rng)) * height));
    const cv::Rect r(int(uni(rng) * (width - w)), int(uni(rng) * (height - h)), w, h);
    field(r) += cv::Scalar(uni(rng) - 0.5);
  }
  double lo = 0, hi = 0;
  cv::minMaxLoc(field, &lo, &hi);
  const double span = hi > lo ? hi - lo : 1.0;
  std::array<double, 3> tint{};
  for (double& t : tint) t = 0.6 + 0.4 * uni(rng);
  cv::Mat out(height, width, CV_32FC3);
  for (int y = 0; y < height; ++y) {
    const double* f = field.ptr<double>(y);
    auto* o = out.ptr<cv::Vec3f>(y);
    for (int x = 0; x < width; ++x) {
      const double e = floor * std::pow(10.0, decades * (f[x] - lo) / span);
      for (int c = 0; c < 3; ++c) o[x][c] = float(e * tint[c]);
    }
  }
  return out;
}

cv::Mat shoot_frame(const cv::Mat& radiance, double exposure_us, const SyntheticCamera& camera, std::uint32_t seed,
                    CfaPattern cfa) {
  CV_Assert(radiance.type() == CV_32FC3);
  const bool raw = cfa != CfaPattern::kNone;
  const int channels = raw ? 1 : 3;
  cv::Mat noise(radiance.rows, radiance.cols * channels, CV_32FC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 1.0);
  const double seconds = exposure_us * 1e-6;
  const double range = camera.max_value() - camera.black_level;
  const int depth = camera.bit_depth == 8 ? CV_8U : CV_16U;
  cv::Mat frame(radiance.size(), CV_MAKETYPE(depth, channels));
  for (int y = 0; y < radiance.rows; ++y) {
    const auto* e = radiance.ptr<cv::Vec3f>(y);
    const float* n = noise.ptr<float>(y);
    for (int x = 0; x < radiance.cols; ++x) {
      for (int k = 0; k < channels; ++k) {
        const int c = raw ? cfa_colour(cfa, y, x) : k;
        const double electrons = e[x][c] * camera.channel_gain[c] * seconds * camera.full_well_e;
        const double noisy = electrons + std::sqrt(electrons + camera.read_noise_e * camera.read_noise_e) *
                                             n[x * channels + k];
        const double s = noisy / camera.full_well_e;
        // A linear sensor keeps its noise below the pedestal; a tone curve cannot.
        const double v = camera.response == SyntheticResponseKind::kLinear ? std::min(s, 1.0) : camera.respond(s);
        const double dn = std::clamp(std::round(camera.black_level + v * range), 0.0, double(camera.max_value()));
        if (depth == CV_8U) {
          frame.ptr<std::uint8_t>(y)[x * channels + k] = static_cast<std::uint8_t>(dn);
        } else {
          frame.ptr<std::uint16_t>(y)[x * channels + k] = static_cast<std::uint16_t>(dn);
        }
      }
    }
  }
  return frame;
}

std::vector<BracketFrame> shoot_bracket(const cv::Mat& radiance, const std::vector<double>& exposures_us,
                                        const SyntheticCamera& camera, std::uint32_t seed, CfaPattern cfa) {
  std::vector<BracketFrame> frames;
  for (std::size_t k = 0; k < exposures_us.size(); ++k) {
    frames.push_back({shoot_frame(radiance, exposures_us[k], camera, seed + std::uint32_t(k), cfa), exposures_us[k],
                      "sim_" + std::to_string(k)});
  }
  return frames;
}

cv::Mat synthetic_merge_truth(const cv::Mat& radiance, const SyntheticCamera& camera) {
  const double s_mid = camera.invert(0.5);
  cv::Mat out;
  cv::multiply(radiance,
               cv::Scalar(camera.channel_gain[0] / s_mid, camera.channel_gain[1] / s_mid, camera.channel_gain[2] / s_mid),
               out);
  return out;
}

cv::Mat best_exposure_weight(const cv::Mat& radiance, const std::vector<double>& exposures_us,
                             const SyntheticCamera& camera) {
  const SensorLevels levels = levels_of(camera);
  const double range = camera.max_value() - camera.black_level;
  cv::Mat out(radiance.size(), CV_32FC3, cv::Scalar::all(0));
  for (int y = 0; y < radiance.rows; ++y) {
    const auto* e = radiance.ptr<cv::Vec3f>(y);
    auto* o = out.ptr<cv::Vec3f>(y);
    for (int x = 0; x < radiance.cols; ++x) {
      for (int c = 0; c < 3; ++c) {
        double best = 0;
        for (double t : exposures_us) {
          const double s = e[x][c] * camera.channel_gain[c] * t * 1e-6;
          best = std::max(best, hat_weight(camera.black_level + camera.respond(s) * range, levels));
        }
        o[x][c] = float(best);
      }
    }
  }
  return out;
}

}  // namespace omnilux
