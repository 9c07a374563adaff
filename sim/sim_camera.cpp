#include "sim/sim_camera.h"

#include <algorithm>
#include <cmath>
#include <thread>

#include <fmt/format.h>

#include "core/error.h"
#include "core/log.h"
#include "sim/frame_format.h"
#include "sim/sim_bracket.h"

namespace omnilux {
namespace {

// The acquisition thread sleeps in slices this long, so stop() is answered promptly.
constexpr std::chrono::milliseconds kStopSlice{20};

bool is_viewport(const CameraOptions& o) { return o.role == CameraRole::kViewport; }

}  // namespace

SimBackend::SimBackend(const CameraOptions& options, SceneOptions scene, std::string scene_source)
    : scene_(std::move(scene)), scene_source_(std::move(scene_source)) {
  const std::vector<CapturePosition>& positions = options.positions.empty() ? scene_.fisheye.positions : options.positions;
  position_ = positions.front();
}

int SimBackend::native_width() const { return is_viewport(options()) ? scene_.viewport.width : scene_.fisheye.width; }
int SimBackend::native_height() const {
  return is_viewport(options()) ? scene_.viewport.height : scene_.fisheye.height;
}

double SimBackend::default_exposure_us() const {
  if (is_viewport(options())) {
    // An auto-exposed viewport streams at its auto-exposure, locked.
    return scene_.viewport.exposure_us > 0 || !rig_ ? scene_.viewport.exposure_us : sim_live_exposure_us(*rig_);
  }
  const FisheyeSimOptions& f = scene_.fisheye;
  // A bracket's middle frame, else the middle of the range (where planning meters first).
  return f.exposures_us.empty() ? std::sqrt(f.min_exposure_us * f.max_exposure_us) : f.exposures_us[f.exposures_us.size() / 2];
}

std::string SimBackend::device_description() const { return "sim " + scene_source_; }

CameraCapabilities SimBackend::query_capabilities() const {
  CameraCapabilities c;
  c.exposure_metadata = true;  // a render knows the exposure it was made with
  c.exposure_latency_frames = 0;
  c.gain_control = true;
  c.selects_position = !is_viewport(options());
  c.poses_board = is_viewport(options());
  if (!is_viewport(options())) {
    c.min_exposure_us = scene_.fisheye.min_exposure_us;
    c.max_exposure_us = scene_.fisheye.max_exposure_us;
    c.max_gain = scene_.fisheye.max_gain;
  }
  return c;
}

Status SimBackend::open_device() {
  try {
    rig_ = SimRig::shared(scene_);
  } catch (const Error& e) {
    return fail(e.code(), "scene " + scene_source_ + ": " + e.what());
  }
  std::lock_guard lock(mutex_);
  frames_since_open_ = 0;
  board_view_.reset();
  return {};
}

void SimBackend::close_device() { rig_.reset(); }

Status SimBackend::validate_device(StreamConfig& config) const {
  // The scene fixes the image size: a different one is adjusted to it.
  config.width = native_width();
  config.height = native_height();
  const int bits = is_viewport(options()) ? scene_.viewport.sensor.bit_depth : scene_.fisheye.sensor.bit_depth;
  if (!sensor_supports(bits, config.pixel_format)) {
    return fail(ErrorCode::kUnsupported, fmt::format("the scene's {}-bit sensor cannot deliver {}", bits,
                                                     pixel_format_name(config.pixel_format)));
  }
  if (config.exposure_us == 0) config.exposure_us = default_exposure_us();
  return {};
}

Status SimBackend::configure_device(const StreamConfig& config) {
  stream_ = config;
  std::lock_guard lock(mutex_);
  exposure_us_ = config.exposure_us;
  gain_ = config.gain;
  return {};
}

Status SimBackend::start_device() {
  std::lock_guard lock(mutex_);
  next_sequence_ = 0;
  next_due_ = std::chrono::steady_clock::now();
  return {};
}

void SimBackend::stop_device() {}

Result<Frame> SimBackend::acquire_frame_device(const std::stop_token& stop) {
  std::chrono::steady_clock::time_point due;
  {
    std::lock_guard lock(mutex_);
    due = next_due_;
  }
  while (std::chrono::steady_clock::now() < due) {
    if (stop.stop_requested()) return fail(ErrorCode::kCancelled, "stopped");
    std::this_thread::sleep_for(std::min<std::chrono::steady_clock::duration>(
        kStopSlice, due - std::chrono::steady_clock::now()));
  }
  if (stop.stop_requested()) return fail(ErrorCode::kCancelled, "stopped");

  Frame frame;
  std::uint64_t index = 0;
  CapturePosition position;
  std::optional<int> board_view;
  {
    // The sequence and the controls are taken together: a setting applies exactly from
    // the first frame numbered after it.
    std::lock_guard lock(mutex_);
    frame.sequence = next_sequence_++;
    index = frames_since_open_++;
    frame.exposure_us = exposure_us_;
    frame.gain = gain_;
    position = position_;
    board_view = board_view_;
    const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(1.0 / stream_.frame_rate_hz));
    next_due_ = std::max(next_due_ + period, std::chrono::steady_clock::now());
  }
  const ExposureSettings settings{frame.exposure_us, frame.gain};
  try {
    if (is_viewport(options()) && board_view && *board_view >= 0) {
      frame.image = rig_->viewport_view_frame(*board_view, index, settings, stream_.pixel_format);
    } else if (is_viewport(options())) {
      const bool board = board_view ? *board_view == Camera::kBoardOnTable
                                    : static_cast<double>(index) < kBoardSeconds * stream_.frame_rate_hz;
      frame.image = rig_->viewport_frame(index, settings, board, stream_.pixel_format);
    } else {
      frame.image = rig_->fisheye_frame_at(position, index, settings, stream_.pixel_format);
    }
  } catch (const Error& e) {
    return fail(e.code(), std::string("render failed: ") + e.what());
  }
  frame.pixel_format = stream_.pixel_format;
  frame.width = frame.image.cols;
  frame.height = frame.image.rows;
  frame.requested_exposure_us = frame.exposure_us;
  return frame;
}

Result<AppliedControl> SimBackend::set_exposure_device(double exposure_us) {
  std::lock_guard lock(mutex_);
  // A sensor takes what its range allows, as a real one does.
  if (!is_viewport(options())) {
    exposure_us = std::clamp(exposure_us, scene_.fisheye.min_exposure_us, scene_.fisheye.max_exposure_us);
  }
  exposure_us_ = exposure_us;
  return AppliedControl{exposure_us, next_sequence_};
}

Result<AppliedControl> SimBackend::set_gain_device(double gain) {
  std::lock_guard lock(mutex_);
  gain_ = gain;
  return AppliedControl{gain, next_sequence_};
}

Status SimBackend::select_position_device(const CapturePosition& position) {
  if (is_viewport(options())) return fail(ErrorCode::kUnsupported, "a viewport camera has no capture positions");
  std::lock_guard lock(mutex_);
  position_ = position;
  return {};
}

Status SimBackend::select_calibration_view_device(int index) {
  if (index >= 0) {
    try {
      rig_->viewport_view_radiance(index);  // rendered here, so that the stream does not stall on it
    } catch (const Error& e) {
      return fail(e.code(), "calibration view " + std::to_string(index) + ": " + e.what());
    }
  }
  std::lock_guard lock(mutex_);
  board_view_ = index;
  return {};
}

Result<std::unique_ptr<Camera>> make_sim_camera(const CameraOptions& options, const SceneOptions& scene,
                                                const std::string& scene_source) {
  if (const Problems problems = scene.validate(); !problems.empty()) {
    return fail(ErrorCode::kInvalidInput,
                "camera '" + options.name + "': scene " + scene_source + ": " + problems.front().field + ": " +
                    problems.front().message);
  }
  if (options.role == CameraRole::kFisheye) {
    // The config may move the fisheye (its positions win); tags it does not give come
    // from the scene.
    for (const CapturePosition& p : options.positions) {
      if (p.tag != "C1" && p.tag != "C2") {
        return fail(ErrorCode::kInvalidArgument, "camera '" + options.name + "': capture position '" + p.tag +
                                                     "' is not C1 or C2");
      }
    }
  }
  CameraOptions effective = options;
  if (effective.role == CameraRole::kFisheye && effective.positions.empty()) {
    effective.positions = scene.fisheye.positions;
  }
  auto backend = std::make_unique<SimBackend>(effective, scene, scene_source);
  return std::make_unique<Camera>(std::move(effective), std::move(backend));
}

}  // namespace omnilux
