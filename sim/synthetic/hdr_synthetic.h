// Synthetic brackets with known response and true radiance, for tests and benchmarks
// (as COLMAP's scene/synthetic.h does for reconstruction): a seeded radiance image,
// a camera with a chosen response, shot and read noise, quantisation and saturation.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "pipeline/hdr/hdr_bracket.h"
#include "pipeline/hdr/hdr_options.h"

namespace omnilux {

enum class SyntheticResponseKind {
  kGamma,   // v = s^(1/gamma)
  kSCurve,  // v = 0.6·u + 0.4·smoothstep(u), u = s^(1/gamma): a toe and a shoulder
  kLinear,  // v = s, on top of a black level
};

struct SyntheticCamera {
  SyntheticResponseKind response = SyntheticResponseKind::kGamma;
  double gamma = 2.2;
  int bit_depth = 8;          // 8: CV_8U frames; 9..16: CV_16U frames, LSB-aligned
  double black_level = 0;     // DN of zero signal (a pedestal)
  double full_well_e = 2e4;   // electrons at saturation: sets the shot noise
  double read_noise_e = 4;    // electrons RMS
  std::array<double, 3> channel_gain = {0.8, 1.0, 0.7};  // B, G, R sensitivity

  int max_value() const { return (1 << bit_depth) - 1; }
  // The normalised response: sensor signal s in [0, 1] -> v in [0, 1]; DN = black + v·(max - black).
  double respond(double s) const;
  // Its inverse, v -> s.
  double invert(double v) const;
  // The truth of what ResponseCurve::exposure returns: X(z) = s(z) / s(mid-range DN).
  double relative_exposure(double z) const;
};

// Seeded radiance, CV_32FC3, spanning `decades` (log10) above `floor`: smooth bumps, a
// gradient and sharp-edged patches, with a tint per channel.
cv::Mat synthetic_radiance(int width, int height, double decades, double floor, std::uint32_t seed);

// One frame of `radiance` (signal s = E·gain·Δt in seconds, saturating at s = 1), with
// noise from `seed`. With a CFA pattern the frame is the single-channel mosaic.
cv::Mat shoot_frame(const cv::Mat& radiance, double exposure_us, const SyntheticCamera& camera, std::uint32_t seed,
                    CfaPattern cfa = CfaPattern::kNone);

// A bracket of frames named "sim_<k>", frame k with exposures_us[k] and seed + k.
std::vector<BracketFrame> shoot_bracket(const cv::Mat& radiance, const std::vector<double>& exposures_us,
                                        const SyntheticCamera& camera, std::uint32_t seed,
                                        CfaPattern cfa = CfaPattern::kNone);

// What a perfect merge returns (ResponseCurve's scale: X per second): E·gain / s_mid.
cv::Mat synthetic_merge_truth(const cv::Mat& radiance, const SyntheticCamera& camera);

// Per pixel and channel, the largest hat weight any exposure gives the noise-free
// signal: where it is high, at least one frame is well exposed. CV_32FC3.
cv::Mat best_exposure_weight(const cv::Mat& radiance, const std::vector<double>& exposures_us,
                             const SyntheticCamera& camera);

}  // namespace omnilux
