#include "sim/sim_rig.h"

#include <numbers>

#include "core/log.h"
#include "sim/calibration_views.h"
#include "sim/frame_format.h"
#include "sim/image_renderer.h"
#include "sim/random.h"
#include "sim/rig_cameras.h"

namespace omnilux {
namespace {

// Noise streams of the two kinds of camera, apart for every seed.
constexpr std::uint64_t kViewportNoise = 0x71E3;
constexpr std::uint64_t kFisheyeNoise = 0xF15E;
// Calibration views' streams (gather, render, noise) start here, apart from the board's
// (1) and the background's (0).
constexpr std::uint64_t kCalibrationViewStreams = 0x1000;

std::string view_key(int view) { return "viewport/view" + std::to_string(view); }

std::uint64_t tag_key(const std::string& tag) {
  std::uint64_t h = 0;
  for (unsigned char c : tag) h = sim::hash(h, c);
  return h;
}

}  // namespace

SimRig::SimRig(SceneOptions options)
    : scene_(std::move(options)), viewport_(sim_viewport_camera(scene_.options().viewport)) {
  for (const CapturePosition& p : scene_.options().fisheye.positions) {
    fisheyes_.emplace(p.tag, sim_fisheye_camera(scene_.options().fisheye, p.tag));
  }
}

std::shared_ptr<const SimRig> SimRig::shared(const SceneOptions& options) {
  static std::mutex mutex;
  static std::vector<std::weak_ptr<const SimRig>> rigs;
  std::lock_guard lock(mutex);
  std::erase_if(rigs, [](const auto& w) { return w.expired(); });
  for (const auto& weak : rigs) {
    if (auto rig = weak.lock(); rig && rig->options() == options) return rig;
  }
  auto rig = std::make_shared<const SimRig>(options);
  rigs.push_back(rig);
  return rig;
}

const FisheyeCamera& SimRig::fisheye_camera(const std::string& tag) const {
  const auto it = fisheyes_.find(tag);
  if (it == fisheyes_.end()) {
    throw Error(ErrorCode::kNotFound, "scene '" + options().name + "' has no fisheye capture position '" + tag + "'");
  }
  return it->second;
}

std::vector<std::string> SimRig::position_tags() const {
  std::vector<std::string> tags;
  for (const CapturePosition& p : options().fisheye.positions) tags.push_back(p.tag);
  return tags;
}

const cv::Mat& SimRig::cached(const std::string& key, const std::function<cv::Mat()>& render) const {
  std::lock_guard lock(mutex_);
  auto it = cache_.find(key);
  if (it == cache_.end()) it = cache_.emplace(key, render()).first;
  return it->second;
}

cv::Mat SimRig::render_viewport(bool board, const HeldBoard* held, std::uint64_t seed) const {
  const ViewportSimOptions& v = options().viewport;
  RadianceRenderOptions r;
  r.width = v.width;
  r.height = v.height;
  r.supersampling = board || held ? v.calibration_supersampling : v.supersampling;
  r.edge_supersampling = v.edge_supersampling;
  r.board = board;
  r.held_board = held;
  r.seed = seed;
  const TsaiCamera& camera = viewport_;
  return render_radiance(
      scene_, [&camera](const Eigen::Vector2d& px) -> std::optional<Ray> { return camera.ray_through_pixel(px); }, r);
}

const cv::Mat& SimRig::viewport_radiance(bool board) const {
  return cached(board ? "viewport/board" : "viewport",
                [&] { return render_viewport(board, nullptr, sim::hash(seed(), kViewportNoise, board ? 1 : 0)); });
}

BoardPose SimRig::calibration_view_pose(int view) const {
  return omnilux::calibration_view_pose(viewport_, scene_.board(), view);
}

const cv::Mat& SimRig::viewport_view_radiance(int view) const {
  const BoardPose pose = calibration_view_pose(view);  // throws for a bad view before the cache is locked
  return cached(view_key(view), [&] {
    const std::uint64_t key = kCalibrationViewStreams + static_cast<std::uint64_t>(view);
    const HeldBoard held = scene_.hold_board(pose, sim::hash(seed(), kViewportNoise, key));
    return render_viewport(false, &held, sim::hash(seed(), kViewportNoise, key + 1));
  });
}

const cv::Mat& SimRig::radiance_of(const std::string& key, const FisheyeCamera& camera) const {
  return cached("fisheye/" + key, [&] {
    const FisheyeSimOptions& f = options().fisheye;
    const double half_fov = f.fov_deg * std::numbers::pi / 360.0;
    RadianceRenderOptions r;
    r.width = f.width;
    r.height = f.height;
    r.supersampling = f.supersampling;
    r.edge_supersampling = f.edge_supersampling;
    r.seed = sim::hash(seed(), kFisheyeNoise, tag_key(key));
    return render_radiance(
        scene_,
        [&camera, half_fov](const Eigen::Vector2d& px) -> std::optional<Ray> {
          const std::optional<double> theta = camera.theta_of_pixel(px);
          if (!theta || *theta > half_fov) return std::nullopt;
          return camera.ray(px);
        },
        r);
  });
}

const cv::Mat& SimRig::factor_of(const std::string& key, const FisheyeCamera& camera) const {
  return cached("factor/" + key, [&] { return sim_fisheye_factor(camera, options().fisheye); });
}

const cv::Mat& SimRig::fisheye_radiance(const std::string& tag) const {
  return radiance_of(tag, fisheye_camera(tag));
}

const cv::Mat& SimRig::fisheye_factor(const std::string& tag) const { return factor_of(tag, fisheye_camera(tag)); }

std::pair<std::string, const FisheyeCamera*> SimRig::posed_fisheye(const CapturePosition& position) const {
  for (const CapturePosition& p : options().fisheye.positions) {
    if (p == position) return {p.tag, &fisheye_camera(p.tag)};
  }
  std::string key = position.tag + "@";
  for (double v : position.position_m) key += std::to_string(v) + ",";
  for (double v : position.rotation_deg) key += std::to_string(v) + ",";
  std::lock_guard lock(mutex_);
  auto it = other_poses_.find(key);
  if (it == other_poses_.end()) {
    FisheyeSimOptions moved = options().fisheye;
    moved.positions = {position};
    it = other_poses_.emplace(key, sim_fisheye_camera(moved, position.tag)).first;
  }
  return {key, &it->second};
}

cv::Mat SimRig::record(const std::string& key, const cv::Mat& radiance, const cv::Mat& factor,
                       const SensorOptions& sensor, const ExposureSettings& settings, std::uint64_t noise_key,
                       PixelFormat format) const {
  if (!sensor_supports(sensor.bit_depth, format)) {
    throw Error(ErrorCode::kUnsupported, "the " + std::to_string(sensor.bit_depth) + "-bit sensor of scene '" +
                                             options().name + "' cannot deliver " +
                                             std::string(pixel_format_name(format)));
  }
  SensorOptions effective = sensor;
  effective.bit_depth = effective_bit_depth(sensor.bit_depth, format);
  const bool mono = pixel_format_channels(format) == 1 && !pixel_format_is_bayer(format);
  const cv::Mat& input = mono ? cached(key + "/luminance", [&] { return luminance(radiance); }) : radiance;
  return pack_codes(expose(input, factor, effective, settings, noise_key), effective.bit_depth, format);
}

cv::Mat SimRig::viewport_frame(std::uint64_t index, const ExposureSettings& settings, bool board,
                               PixelFormat format) const {
  return record(board ? "viewport/board" : "viewport", viewport_radiance(board), cv::Mat(), options().viewport.sensor,
                settings, sim::hash(seed(), kViewportNoise + (board ? 1 : 0), index), format);
}

cv::Mat SimRig::viewport_view_frame(int view, std::uint64_t index, const ExposureSettings& settings,
                                    PixelFormat format) const {
  const std::uint64_t key = kCalibrationViewStreams + static_cast<std::uint64_t>(view);
  return record(view_key(view), viewport_view_radiance(view), cv::Mat(), options().viewport.sensor, settings,
                sim::hash(seed(), kViewportNoise + key, index), format);
}

cv::Mat SimRig::fisheye_frame(const std::string& tag, std::uint64_t index, const ExposureSettings& settings,
                              PixelFormat format) const {
  return record("fisheye/" + tag, fisheye_radiance(tag), fisheye_factor(tag), options().fisheye.sensor, settings,
                sim::hash(sim::hash(seed(), kFisheyeNoise), tag_key(tag), index), format);
}

cv::Mat SimRig::fisheye_frame_at(const CapturePosition& position, std::uint64_t index,
                                 const ExposureSettings& settings, PixelFormat format) const {
  const auto [key, camera] = posed_fisheye(position);
  return record("fisheye/" + key, radiance_of(key, *camera), factor_of(key, *camera), options().fisheye.sensor,
                settings, sim::hash(sim::hash(seed(), kFisheyeNoise), tag_key(key), index), format);
}

}  // namespace omnilux
