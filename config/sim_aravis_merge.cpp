// The merge side of config/sim_aravis.h.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "config/sim_aravis.h"
#include "pipeline/hdr_bracket.h"
#include "pipeline/hdr_merge.h"
#include "pipeline/response_curve.h"

namespace omnilux {

HdrErrorStats SimFisheyeSource::merge_error(const std::vector<Frame>& bracket) const {
  std::vector<BracketFrame> frames;
  for (const Frame& f : bracket) {
    cv::Mat bgr = f.image;
    if (f.pixel_format == PixelFormat::kRgb8) cv::cvtColor(f.image, bgr, cv::COLOR_RGB2BGR);
    frames.push_back({bgr, f.exposure_us, f.camera + " frame " + std::to_string(f.sequence)});
  }
  const ResponseCurve curve = ResponseCurve::recovered({8, double(black_code_), 255.0},
                                                       std::vector<std::vector<double>>(3, log_response_));
  HdrOptions hdr;
  hdr.threads = 1;
  const HdrImage merged = merge_bracket(frames, curve, hdr);

  std::vector<double> errors;
  std::size_t inside = 0;
  for (int y = 0; y < truth_.rows; ++y) {
    for (int x = 0; x < truth_.cols; ++x) {
      if (!inside_.at<unsigned char>(y, x)) continue;
      inside += 3;
      if (merged.mask.at<unsigned char>(y, x) != 0) continue;
      const cv::Vec3f m = merged.radiance.at<cv::Vec3f>(y, x), t = truth_.at<cv::Vec3f>(y, x);
      for (int c = 0; c < 3; ++c) {
        if (t[c] > 0) errors.push_back(std::abs(m[c] / t[c] - 1));
      }
    }
  }
  HdrErrorStats s;
  s.samples = errors.size();
  s.measured_fraction = inside ? static_cast<double>(errors.size()) / inside : 0;
  if (errors.empty()) return s;
  std::sort(errors.begin(), errors.end());
  s.median = errors[errors.size() / 2];
  s.p99 = errors[errors.size() * 99 / 100];
  s.max = errors.back();
  return s;
}

}  // namespace omnilux
