#include "sim/sim_aravis.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/hdr/hdr_bracket.h"
#include "pipeline/hdr/hdr_merge.h"
#include "pipeline/hdr/response_curve.h"
#include "sim/scene_loader.h"
#include "sim/sensor.h"
#include "sim/sim_bracket.h"
#include "sim/sim_rig.h"

namespace omnilux {

SimFisheyeSource::SimFisheyeSource(double scale, const std::string& tag) : tag_(tag) {
  SceneOptions o = scaled_scene(builtin_lab_scene(), scale);
  o.lighting.cell_m = 0.3;
  o.lighting.hemisphere_samples = 4;
  o.lighting.table_hemisphere_samples = 4;
  o.lighting.table_cell_m = 0.1;
  o.fisheye.sensor.noise = false;
  rig_ = std::make_shared<const SimRig>(std::move(o));
  const FisheyeSimOptions& f = rig_->options().fisheye;
  width_ = f.width;
  height_ = f.height;
  pixel_format_ = f.pixel_format;
  gain_ = f.gain;
  exposures_us_ = sim_fisheye_bracket(*rig_, tag_).exposures_us;

  const cv::Mat& factor = rig_->fisheye_factor(tag_);
  cv::Mat factor3;
  cv::merge(std::vector<cv::Mat>(3, factor), factor3);
  cv::multiply(rig_->fisheye_radiance(tag_), factor3, truth_, f.gain * f.sensor.sensitivity);
  inside_ = factor > 0;

  const ResponseOptions& response = f.sensor.response;
  const int max = max_code(8);
  black_code_ = static_cast<int>(std::ceil(response.black_level * max));
  // Codes at and below black have weight zero in the merge; their X only has to be
  // finite and positive.
  const double floor_x = std::max(invert_response(response, (black_code_ + 0.5) / max), 1e-9);
  for (int z = 0; z <= max; ++z) {
    const double x = z <= black_code_ ? floor_x : std::max(floor_x, invert_response(response, double(z) / max));
    log_response_.push_back(std::log(x));
  }
}

SimFisheyeSource::~SimFisheyeSource() = default;

void SimFisheyeSource::serve(AravisGvFakeServer& server) const {
  server.set_fill(aravis_fill_from_images([rig = rig_, tag = tag_, served = served_](const AravisFakeFrame& f) {
    ++*served;
    // Noise index 0 for every frame: the rig is noiseless.
    return rig->fisheye_frame(tag, 0, {f.exposure_us, f.gain}, f.pixel_format);
  }));
}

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
