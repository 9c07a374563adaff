#include "sim/sensor.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>

#include "core/error.h"
#include "sim/random.h"

namespace omnilux {
namespace {

double curve(const ResponseOptions& r, double x) {
  switch (r.curve) {
    case SensorCurve::kSrgb:
      return x <= 0.0031308 ? 12.92 * x : 1.055 * std::pow(x, 1 / 2.4) - 0.055;
    case SensorCurve::kGamma:
      return std::pow(x, 1 / r.gamma);
    case SensorCurve::kSCurve: {
      const double y = std::pow(x, 1 / r.gamma);
      return (1 - r.s_strength) * y + r.s_strength * y * y * (3 - 2 * y);
    }
    case SensorCurve::kLinear:
      return x;
  }
  return x;
}

double inverse_curve(const ResponseOptions& r, double c) {
  switch (r.curve) {
    case SensorCurve::kSrgb:
      return c <= 12.92 * 0.0031308 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
    case SensorCurve::kGamma:
      return std::pow(c, r.gamma);
    case SensorCurve::kSCurve: {
      // (1-s)·y + s·(3y² - 2y³) is strictly increasing on [0, 1] for s < 1: bisect.
      double lo = 0, hi = 1;
      for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        const double v = (1 - r.s_strength) * mid + r.s_strength * mid * mid * (3 - 2 * mid);
        (v < c ? lo : hi) = mid;
      }
      return std::pow(0.5 * (lo + hi), r.gamma);
    }
    case SensorCurve::kLinear:
      return c;
  }
  return c;
}

}  // namespace

double apply_response(const ResponseOptions& response, double x) {
  x = std::clamp(x, 0.0, 1.0);
  return response.black_level + (1 - response.black_level) * curve(response, x);
}

double invert_response(const ResponseOptions& response, double v) {
  const double c = std::clamp((v - response.black_level) / (1 - response.black_level), 0.0, 1.0);
  return inverse_curve(response, c);
}

int max_code(int bit_depth) { return (1 << bit_depth) - 1; }

cv::Mat sensor_signal(const cv::Mat& radiance, const cv::Mat& factor, const SensorOptions& sensor,
                      const ExposureSettings& settings) {
  if (radiance.type() != CV_32FC3 && radiance.type() != CV_32FC1) {
    throw Error(ErrorCode::kInvalidArgument, "sensor_signal: radiance must be CV_32FC3 or CV_32FC1");
  }
  if (!factor.empty() && (factor.type() != CV_32FC1 || factor.size() != radiance.size())) {
    throw Error(ErrorCode::kInvalidArgument, "sensor_signal: the lens factor must be CV_32FC1 of the image's size");
  }
  const double scale = settings.exposure_us * 1e-6 * settings.gain * sensor.sensitivity;
  cv::Mat signal;
  radiance.convertTo(signal, radiance.type(), scale);
  if (!factor.empty()) {
    if (radiance.channels() == 1) {
      cv::multiply(signal, factor, signal);
    } else {
      cv::Mat factor3;
      cv::merge(std::vector<cv::Mat>{factor, factor, factor}, factor3);
      cv::multiply(signal, factor3, signal);
    }
  }
  return signal;
}

cv::Mat expose(const cv::Mat& radiance, const cv::Mat& factor, const SensorOptions& sensor,
               const ExposureSettings& settings, std::uint64_t noise_key) {
  const cv::Mat signal = sensor_signal(radiance, factor, sensor, settings);
  const int top = max_code(sensor.bit_depth);
  const bool eight = sensor.bit_depth == 8;
  // Up to 12 bits, code c is the number of thresholds x_k = response⁻¹((k - ½) / top),
  // k = 1..top, at or below x: the same as round(response(x) · top), without a pow per
  // sample. 16 bits evaluate the curve.
  std::vector<double> thresholds;
  if (sensor.bit_depth <= 12) {
    thresholds.resize(static_cast<std::size_t>(top));
    for (int k = 1; k <= top; ++k) thresholds[k - 1] = invert_response(sensor.response, (k - 0.5) / top);
  }
  const double gain = settings.gain, full_well = sensor.full_well_e, read = sensor.read_noise_e / full_well;
  const int channels = radiance.channels();
  cv::Mat out(radiance.size(), CV_MAKETYPE(eight ? CV_8U : CV_16U, channels));
  cv::parallel_for_(cv::Range(0, radiance.rows), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      const sim::RandomStream rng(sim::hash(noise_key, static_cast<std::uint64_t>(y)));
      const float* s = signal.ptr<float>(y);
      for (int i = 0; i < radiance.cols * channels; ++i) {
        double x = s[i];
        if (sensor.noise) {
          const double electrons = std::max(0.0, x / gain * full_well);
          const auto [shot, dark] = rng.normal_pair(static_cast<std::uint64_t>(i));
          x += gain * std::sqrt(electrons) / full_well * shot + read * dark;
        }
        x = std::clamp(x, 0.0, 1.0);
        int code;
        if (!thresholds.empty()) {
          // Codes below the black level's are never produced: the thresholds start there.
          code = static_cast<int>(std::upper_bound(thresholds.begin(), thresholds.end(), x) - thresholds.begin());
        } else {
          code = static_cast<int>(std::lround(apply_response(sensor.response, x) * top));
        }
        if (eight) {
          out.ptr<std::uint8_t>(y)[i] = static_cast<std::uint8_t>(code);
        } else {
          out.ptr<std::uint16_t>(y)[i] = static_cast<std::uint16_t>(code);
        }
      }
    }
  });
  return out;
}

}  // namespace omnilux
