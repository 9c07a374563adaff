// Camera response recovery from a shutter bracket (Debevec & Malik, SIGGRAPH 1997).
//
// Per channel, g(z) = ln(E·Δt) is tabulated at knots over [0, 2^bits - 1] (256 knots, so
// one per level for 8-bit data; 16-bit data is interpolated between knots, not binned)
// and solved with the log exposures of the sampled pixels in one weighted linear
// least-squares problem: data rows w(z)·(g(z) - ln E_i - ln Δt_j), smoothness rows
// λ·w(z)·g''(z), and g(mid-range) = 0. The pixels' unknowns are eliminated (their
// block of the normal equations is diagonal), leaving a knots x knots system. Samples
// far off the first solution (motion, flicker, hot pixels) are dropped and the system
// solved again.
#pragma once

#include <vector>

#include <opencv2/core/types.hpp>

#include "pipeline/hdr/hdr_bracket.h"
#include "pipeline/hdr/hdr_options.h"
#include "pipeline/hdr/response_curve.h"

namespace omnilux {

struct RecoveryReport {
  int samples = 0;  // pixel locations used per channel
  // Per channel: the largest fall of g (ln units) that monotonicity had to remove, and
  // the weighted RMS residual of the data rows (ln units).
  std::vector<double> monotonic_fix;
  std::vector<double> rms_residual;
  std::vector<int> outliers;  // samples left out per channel: far off the first solution
};

// Recovers the response from `frames` (any order; at least two different exposures),
// with options.lambda, options.samples, the levels and options.cfa (raw frames are
// recovered per CFA colour). Throws Error(kInvalidInput) when the bracket cannot
// determine a curve (one exposure, nothing well exposed, a curve that is not monotonic
// beyond noise, which means wrong exposure times).
ResponseCurve recover_response(const std::vector<BracketFrame>& frames, const HdrOptions& options,
                               RecoveryReport* report = nullptr);

// The sample locations for one channel of `images` (sorted by exposure, same size and
// type): at most `count` pixels of low local gradient in every frame, spread evenly over
// the range of Σ_j z_j (which rises with radiance for any monotonic response), skipping
// pixels no frame exposes well. Deterministic.
std::vector<cv::Point> select_samples(const std::vector<cv::Mat>& images, int channel, const SensorLevels& levels,
                                      int count);

}  // namespace omnilux
