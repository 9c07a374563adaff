// omnilux bench composite: the per-frame cost of the live compositor against a plain
// copy of the frame (memcpy), at 1280 × 960 and 1920 × 1080, in the same run.
//
// The layers are those of a typical scene: an object covering ~2% of the frame with an
// antialiased rim, and its soft shadow reaching ~4 object radii, so the bounds cover
// about a fifth of the frame. A "composite-full-frame" row puts the bounds over the
// whole frame (a shadow ratio below 1 everywhere): the worst case. Errors are against
// the composite computed directly in float per pixel.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

#include "bench/stages.h"
#include "render/compositor.h"

namespace omnilux::bench {
namespace {

cv::Mat bench_frame(cv::Size size) {
  cv::Mat frame(size, CV_8UC3);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> code(16, 240);
  for (int y = 0; y < size.height; ++y) {
    std::uint8_t* row = frame.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width * 3; ++x) row[x] = static_cast<std::uint8_t>(code(rng));
  }
  return frame;
}

Layers bench_layers(cv::Size size, bool full_frame) {
  Layers layers = Layers::empty(size);
  const double radius = 0.08 * size.height;
  const cv::Point2d centre(0.5 * size.width, 0.45 * size.height);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      const double dx = x - centre.x, dy = (y - centre.y) * 1.6;  // an ellipse: the table seen obliquely
      const double r = std::hypot(x - centre.x, y - centre.y);
      layers.coverage.at<float>(y, x) = static_cast<float>(std::clamp(radius + 0.5 - r, 0.0, 1.0));
      const double shadow_r = std::hypot(dx, dy + radius) / (4 * radius);
      const double ratio = full_frame ? 0.5 + 0.4 * std::min(1.0, shadow_r) : std::min(1.0, 0.35 + 0.65 * shadow_r);
      layers.shadow_ratio.at<cv::Vec3f>(y, x) = cv::Vec3f::all(static_cast<float>(ratio));
      layers.object_radiance.at<cv::Vec3f>(y, x) = cv::Vec3f(0.3f, 0.5f, 0.7f + 0.2f * static_cast<float>(dx / radius));
    }
  }
  layers.update_bounds();
  return layers;
}

nlohmann::json code_errors(const cv::Mat& out, const cv::Mat& frame, const Layers& layers, const ResponseLut& lut) {
  double sum = 0;
  int max = 0;
  for (int y = 0; y < frame.rows; ++y) {
    for (int x = 0; x < frame.cols; ++x) {
      const float c = layers.coverage.at<float>(y, x);
      for (int k = 0; k < 3; ++k) {
        const float v = (1 - c) * layers.shadow_ratio.at<cv::Vec3f>(y, x)[k] * lut.to_linear(frame.at<cv::Vec3b>(y, x)[k]) +
                        c * layers.photometric_scale[2 - k] * layers.object_radiance.at<cv::Vec3f>(y, x)[k];
        const int d = std::abs(static_cast<int>(lut.encode(v)) - out.at<cv::Vec3b>(y, x)[k]);
        sum += d;
        max = std::max(max, d);
      }
    }
  }
  return {{"max_code_error", max}, {"mean_code_error", sum / (3.0 * frame.total())}};
}

}  // namespace

Report run_composite_bench(const Options& options) {
  Report report("composite");
  report.set_plot_error("mean_code_error");
  const int repeats = options.repeats > 0 ? options.repeats : (options.quick ? 5 : 50);
  const ResponseLut lut = ResponseLut::srgb();
  for (const cv::Size size : {cv::Size(1280, 960), cv::Size(1920, 1080)}) {
    const cv::Mat frame = bench_frame(size);
    cv::Mat out(size, CV_8UC3);
    const nlohmann::json size_params = {{"width", size.width}, {"height", size.height}};
    const double copy_ms = median_time_ms(repeats, [&] { std::memcpy(out.data, frame.data, frame.total() * 3); });
    report.add({"memcpy", size_params, copy_ms, {{"mean_code_error", 0.0}}});
    for (bool full : {false, true}) {
      const Layers layers = bench_layers(size, full);
      const Compositor compositor(layers, lut);
      const double ms = median_time_ms(repeats, [&] { compositor.composite(frame, out); });
      nlohmann::json params = size_params;
      params["bounds_fraction"] = static_cast<double>(layers.bounds.area()) / static_cast<double>(size.area());
      params["covered_pixels"] = compositor.covered_pixels();
      params["rim_pixels"] = compositor.rim_pixels();
      params["time_over_memcpy"] = ms / copy_ms;
      report.add({full ? "composite-full-frame" : "composite", params, ms, code_errors(out, frame, layers, lut)});
    }
  }
  return report;
}

}  // namespace omnilux::bench
