// The simulated lab's fisheye served by Aravis's GigE Vision fake camera, and what a
// bracket taken through it must merge to: the end-to-end check of the Aravis backend
// (tests) and its `omnilux bench capture` rows.
#pragma once

#include <atomic>
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "drivers/aravis/aravis_fake.h"
#include "drivers/frame.h"
#include "drivers/pixel_format.h"

namespace omnilux {

class SimRig;

// Relative error |merged / truth - 1| per channel over the pixels inside the image
// circle that the merge did not flag (clipped or dark in every frame).
struct HdrErrorStats {
  double median = 0, p99 = 0, max = 0;
  std::size_t samples = 0;       // channel samples measured
  double measured_fraction = 0;  // of the channel samples inside the image circle
};

class SimFisheyeSource {
 public:
  // The built-in lab (config/scenes/lab.toml) at `scale` of its pixels per axis with a
  // coarse light bake, noiseless (what remains between a merge and the truth is the
  // quantisation), seen from capture position `tag`. Renders the radiance at once: at
  // 1/16 (a 64 × 64 fisheye) in about a second.
  explicit SimFisheyeSource(double scale, const std::string& tag = "C1");
  ~SimFisheyeSource();
  SimFisheyeSource(const SimFisheyeSource&) = delete;
  SimFisheyeSource& operator=(const SimFisheyeSource&) = delete;

  // The scene's fisheye: what the camera should be configured to.
  int width() const { return width_; }
  int height() const { return height_; }
  PixelFormat pixel_format() const { return pixel_format_; }
  double gain() const { return gain_; }
  const std::vector<double>& exposures_us() const { return exposures_us_; }

  // Makes `server` serve the fisheye: each frame is the rig's frame at the exposure and
  // gain the fake camera's registers hold when it fills the buffer.
  void serve(AravisGvFakeServer& server) const;
  int frames_served() const { return served_->load(); }

  // Merges a colour bracket taken through the fake with the sim sensor's own response,
  // X(z) = response⁻¹(z / 255), so that merged radiance is the signal per second,
  // L · lens factor · gain · sensitivity; and compares it with that truth.
  HdrErrorStats merge_error(const std::vector<Frame>& bracket) const;

 private:
  std::shared_ptr<const SimRig> rig_;
  std::string tag_;
  int width_ = 0, height_ = 0;
  PixelFormat pixel_format_ = PixelFormat::kRgb8;
  double gain_ = 1;
  std::vector<double> exposures_us_;
  cv::Mat truth_;                     // CV_32FC3, B, G, R
  cv::Mat inside_;                    // CV_8UC1: 255 inside the image circle
  std::vector<double> log_response_;  // ln X(z), z = 0 .. 255
  int black_code_ = 0;                // codes at and below are black
  std::shared_ptr<std::atomic<int>> served_ = std::make_shared<std::atomic<int>>(0);
};

}  // namespace omnilux
