// The simulated rig: the scene with its cameras, the radiance images they see (rendered
// once, on first use, and kept) and the frames their sensors record at any exposure.
//
// Thread-safe: the sim camera backend's acquisition threads of several cameras share
// one rig.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "drivers/pixel_format.h"
#include "pipeline/calibration/tsai_camera.h"
#include "pipeline/map/fisheye_camera.h"
#include "sim/sensor.h"
#include "sim/sim_scene.h"

namespace omnilux {

class SimRig {
 public:
  // Builds the scene (paint and light bake); throws omnilux::Error (kInvalidInput) for
  // invalid options.
  explicit SimRig(SceneOptions options);

  // A rig for these options shared by everyone who asks while it lives (the viewport and
  // fisheye backends of one scene bake it once).
  static std::shared_ptr<const SimRig> shared(const SceneOptions& options);

  const SceneOptions& options() const { return scene_.options(); }
  const SimScene& scene() const { return scene_; }
  const TsaiCamera& viewport_camera() const { return viewport_; }
  // Throws omnilux::Error (kNotFound) for a tag the scene does not list.
  const FisheyeCamera& fisheye_camera(const std::string& tag) const;
  std::vector<std::string> position_tags() const;

  // Mean radiance over each pixel (CV_32FC3, B, G, R), rendered on first use.
  const cv::Mat& viewport_radiance(bool board) const;
  // The same with the board held in the air at calibration view `view` (≥ 0,
  // sim/calibration_views.h) instead of on the table, rendered as the calibration frame
  // is (calibration_supersampling), its light gathered on first use.
  const cv::Mat& viewport_view_radiance(int view) const;
  // Where the board is held for that view. Throws omnilux::Error (kInvalidArgument) for
  // a negative view.
  BoardPose calibration_view_pose(int view) const;
  const cv::Mat& fisheye_radiance(const std::string& tag) const;
  // The fisheye lens's relative response per pixel (CV_32FC1): falloff × vignetting.
  const cv::Mat& fisheye_factor(const std::string& tag) const;

  // What the sensors record, in `format`'s native layout (sim/frame_format.h). `index`
  // selects the noise: frames of different indices have independent noise, the same
  // index the same bytes. Throws omnilux::Error (kUnsupported) for a 16-bit format of an
  // 8-bit sensor.
  cv::Mat viewport_frame(std::uint64_t index, const ExposureSettings& settings, bool board,
                         PixelFormat format = PixelFormat::kRgb8) const;
  // The viewport with the board held at calibration view `view`.
  cv::Mat viewport_view_frame(int view, std::uint64_t index, const ExposureSettings& settings,
                              PixelFormat format = PixelFormat::kRgb8) const;
  cv::Mat fisheye_frame(const std::string& tag, std::uint64_t index, const ExposureSettings& settings,
                        PixelFormat format = PixelFormat::kRgb8) const;
  // The same from any pose: the scene's fisheye moved to `position` (a pose equal to the
  // scene's for that tag shares its renders). Renders each new pose once, on first use.
  cv::Mat fisheye_frame_at(const CapturePosition& position, std::uint64_t index, const ExposureSettings& settings,
                           PixelFormat format = PixelFormat::kRgb8) const;

 private:
  const cv::Mat& cached(const std::string& key, const std::function<cv::Mat()>& render) const;
  cv::Mat render_viewport(bool board, const HeldBoard* held, std::uint64_t seed) const;
  // The cache key and camera of a pose: the tag for the scene's own poses.
  std::pair<std::string, const FisheyeCamera*> posed_fisheye(const CapturePosition& position) const;
  const cv::Mat& radiance_of(const std::string& key, const FisheyeCamera& camera) const;
  const cv::Mat& factor_of(const std::string& key, const FisheyeCamera& camera) const;
  cv::Mat record(const std::string& key, const cv::Mat& radiance, const cv::Mat& factor, const SensorOptions& sensor,
                 const ExposureSettings& settings, std::uint64_t noise_key, PixelFormat format) const;
  std::uint64_t seed() const { return static_cast<std::uint64_t>(options().seed); }

  SimScene scene_;
  TsaiCamera viewport_;
  std::map<std::string, FisheyeCamera> fisheyes_;
  mutable std::mutex mutex_;
  mutable std::map<std::string, cv::Mat> cache_;
  mutable std::map<std::string, FisheyeCamera> other_poses_;  // guarded by mutex_
};

}  // namespace omnilux
