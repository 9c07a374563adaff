#include "render/composite_metrics.h"

#include <cmath>
#include <limits>

#include "core/error.h"

namespace omnilux {
double composite_peak(const cv::Mat& composite) {
  if (composite.type() == CV_8UC3) return 255.0;
  if (composite.type() == CV_32FC3) return 1.0;
  throw Error(ErrorCode::kInvalidArgument, "compare_composites: a composite must be CV_8UC3 or CV_32FC3");
}

double masked_psnr_db(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask, double peak) {
  cv::Mat fa, fb;
  a.convertTo(fa, CV_64F);
  b.convertTo(fb, CV_64F);
  const int channels = a.channels();
  double sum = 0;
  std::size_t count = 0;
  for (int y = 0; y < a.rows; ++y) {
    const double* pa = fa.ptr<double>(y);
    const double* pb = fb.ptr<double>(y);
    const std::uint8_t* m = mask.ptr<std::uint8_t>(y);
    for (int x = 0; x < a.cols; ++x) {
      if (!m[x]) continue;
      for (int c = 0; c < channels; ++c) {
        const double d = pa[x * channels + c] - pb[x * channels + c];
        sum += d * d;
      }
      count += static_cast<std::size_t>(channels);
    }
  }
  if (count == 0) return std::numeric_limits<double>::quiet_NaN();
  const double mse = sum / static_cast<double>(count);
  if (mse == 0) return std::numeric_limits<double>::infinity();
  return 10 * std::log10(peak * peak / mse);
}

CompositeMetrics compare_composites(const Layers& truth_layers, const cv::Mat& truth_composite,
                                    const Layers& tested_layers, const cv::Mat& tested_composite,
                                    double shadow_epsilon) {
  truth_layers.check();
  tested_layers.check();
  const double peak = composite_peak(truth_composite);
  if (tested_composite.type() != truth_composite.type() || tested_composite.size() != truth_composite.size() ||
      truth_layers.size() != truth_composite.size() || tested_layers.size() != truth_composite.size()) {
    throw Error(ErrorCode::kInvalidArgument,
                "compare_composites: the composites and the layers must have one size and the composites one type");
  }
  const cv::Size size = truth_composite.size();
  cv::Mat object_mask(size, CV_8UC1, cv::Scalar(0)), shadow_mask(size, CV_8UC1, cv::Scalar(0));
  const float below = static_cast<float>(1 - shadow_epsilon);
  CompositeMetrics m;
  double ratio_sum = 0;
  for (int y = 0; y < size.height; ++y) {
    const float* ct = truth_layers.coverage.ptr<float>(y);
    const float* cs = tested_layers.coverage.ptr<float>(y);
    const cv::Vec3f* rt = truth_layers.shadow_ratio.ptr<cv::Vec3f>(y);
    const cv::Vec3f* rs = tested_layers.shadow_ratio.ptr<cv::Vec3f>(y);
    for (int x = 0; x < size.width; ++x) {
      if (ct[x] > 0 || cs[x] > 0) {
        object_mask.at<std::uint8_t>(y, x) = 255;
        ++m.object_pixels;
        continue;
      }
      const bool true_shadow = rt[x][0] < below || rt[x][1] < below || rt[x][2] < below;
      const bool tested_shadow = rs[x][0] < below || rs[x][1] < below || rs[x][2] < below;
      if (true_shadow) {
        shadow_mask.at<std::uint8_t>(y, x) = 255;
        ++m.shadow_pixels;
      }
      if (true_shadow || tested_shadow) {
        for (int c = 0; c < 3; ++c) ratio_sum += std::abs(static_cast<double>(rt[x][c]) - rs[x][c]) / 3;
        ++m.ratio_pixels;
      }
    }
  }
  m.psnr_object_db = masked_psnr_db(truth_composite, tested_composite, object_mask, peak);
  m.psnr_shadow_db = masked_psnr_db(truth_composite, tested_composite, shadow_mask, peak);
  m.shadow_ratio_mae =
      m.ratio_pixels > 0 ? ratio_sum / static_cast<double>(m.ratio_pixels) : std::numeric_limits<double>::quiet_NaN();
  return m;
}

}  // namespace omnilux
