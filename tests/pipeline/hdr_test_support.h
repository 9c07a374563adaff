// Shared by the HDR tests: error statistics of merged radiance against truth.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/core.hpp>

namespace omnilux::testing {

// Median of |a / b - 1| over the samples where `weight` >= min_weight and b > 0.
inline double median_rel_error(const cv::Mat& a, const cv::Mat& b, const cv::Mat& weight, float min_weight) {
  std::vector<double> errors;
  for (int y = 0; y < a.rows; ++y) {
    const float* pa = a.ptr<float>(y);
    const float* pb = b.ptr<float>(y);
    const float* pw = weight.ptr<float>(y);
    for (int i = 0; i < a.cols * a.channels(); ++i) {
      if (pw[i] >= min_weight && pb[i] > 0) errors.push_back(std::abs(pa[i] / pb[i] - 1.0));
    }
  }
  if (errors.empty()) return INFINITY;
  std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
  return errors[errors.size() / 2];
}

// True when every value is finite and non-negative.
inline bool finite_non_negative(const cv::Mat& m) {
  for (int y = 0; y < m.rows; ++y) {
    const float* p = m.ptr<float>(y);
    for (int i = 0; i < m.cols * m.channels(); ++i) {
      if (!std::isfinite(p[i]) || p[i] < 0) return false;
    }
  }
  return true;
}

}  // namespace omnilux::testing
