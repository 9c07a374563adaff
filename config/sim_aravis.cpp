// The sim side of config/sim_aravis.h; the merge side is in sim_aravis_merge.cpp.
#include "config/sim_aravis.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>

#include "config/scene_loader.h"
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

}  // namespace omnilux
