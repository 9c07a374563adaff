#include "runtime/light_meter.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace omnilux {

double srgb_to_linear(double v) {
  return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}

std::optional<double> mean_log_radiance(const cv::Mat& bgr8, double exposure_us, double gain,
                                        const MeteringOptions& options, const Linearize& linearize) {
  if (!(exposure_us > 0) || !(gain > 0) || bgr8.empty() || bgr8.type() != CV_8UC3) return std::nullopt;
  cv::Mat gray;
  cv::cvtColor(bgr8, gray, cv::COLOR_BGR2GRAY);
  const int width = std::clamp(options.size_px, 1, gray.cols);
  const int height = std::max(1, static_cast<int>(std::lround(static_cast<double>(gray.rows) * width / gray.cols)));
  cv::Mat small;
  // Area averaging of the 8-bit values: a box filter is enough to meter, and keeps it cheap.
  cv::resize(gray, small, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  small.convertTo(small, CV_32F, 1.0 / 255.0);

  const double scale = 1.0 / (exposure_us * 1e-6 * gain);
  double sum = 0;
  std::size_t valid = 0;
  for (int y = 0; y < small.rows; ++y) {
    const float* row = small.ptr<float>(y);
    for (int x = 0; x < small.cols; ++x) {
      const double v = row[x];
      if (v <= options.dark_level || v >= options.saturation_level) continue;
      const double linear = linearize(v);
      if (!(linear > 0)) continue;  // log of zero: a response curve's black level
      sum += std::log(linear * scale);
      ++valid;
    }
  }
  const double total = static_cast<double>(small.total());
  if (valid == 0 || static_cast<double>(valid) < options.min_valid_fraction * total) return std::nullopt;
  return sum / static_cast<double>(valid);
}

LightChangeDetector::LightChangeDetector(double threshold, int confirmations)
    : threshold_(threshold), confirmations_(std::max(confirmations, 1)) {}

bool LightChangeDetector::update(double value) {
  last_ = value;
  if (!baseline_) {
    baseline_ = value;
    return false;
  }
  if (std::abs(value - *baseline_) <= threshold_) {
    streak_ = 0;
    return false;
  }
  if (++streak_ < confirmations_) return false;
  streak_ = 0;
  return true;
}

void LightChangeDetector::rebase(double value) {
  baseline_ = value;
  last_ = value;
  streak_ = 0;
}

void LightChangeDetector::reset() {
  baseline_.reset();
  streak_ = 0;
}

}  // namespace omnilux
