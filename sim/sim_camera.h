// The `sim` camera backend: the simulated rig's renders served live through a Camera, as
// a real camera would serve them.
//
// A viewport camera streams background frames of the scene; for the first
// `kBoardSeconds` of frames after open() the board lies on the table, so a daemon that
// calibrates at start finds it (the timeline of a recording: calibration frame, then the
// board is lifted). It poses the board itself (capabilities().poses_board):
// select_calibration_view(i) holds the board in the air at calibration view i
// (sim/calibration_views.h) from the next frame numbered on, rendering that view before
// it returns; select_calibration_view(kBoardOnTable) lays it on the table, where it
// stays (the timeline no longer applies) until the camera is opened again.
//
// A fisheye camera streams what it sees from its selected capture position (the first
// one until select_position()), at the exposure and gain set, which every frame carries
// in its metadata from the first frame rendered after the setting: brackets settle at
// once. Frames are rendered on the acquisition thread, paced to the
// frame rate; the radiance images are rendered once per pose and kept by the shared rig.
#pragma once

#include <chrono>
#include <memory>
#include <mutex>
#include <optional>

#include "drivers/camera.h"
#include "sim/sim_rig.h"

namespace omnilux {

class SimBackend final : public CameraBackend {
 public:
  // Seconds of viewport frames, from open(), that show the board on the table.
  static constexpr double kBoardSeconds = 2.0;

  // `scene` is the scene the device names; the rig is built (or shared) at open().
  // `options` are those of the Camera it will serve.
  SimBackend(const CameraOptions& options, SceneOptions scene, std::string scene_source);

 protected:
  Status open_device() override;
  void close_device() override;
  Status validate_device(StreamConfig& config) const override;
  Status configure_device(const StreamConfig& config) override;
  Status start_device() override;
  void stop_device() override;
  Result<Frame> acquire_frame_device(const std::stop_token& stop) override;
  Result<AppliedControl> set_exposure_device(double exposure_us) override;
  Result<AppliedControl> set_gain_device(double gain) override;
  Status select_position_device(const CapturePosition& position) override;
  Status select_calibration_view_device(int index) override;
  std::string device_description() const override;
  CameraCapabilities query_capabilities() const override;

 private:
  int native_width() const;
  int native_height() const;
  double default_exposure_us() const;

  const SceneOptions scene_;
  const std::string scene_source_;
  std::shared_ptr<const SimRig> rig_;
  StreamConfig stream_;

  std::mutex mutex_;  // guards the controls, the position and the counters below
  double exposure_us_ = 0;
  double gain_ = 1;
  CapturePosition position_;
  // The board: nullopt, the timeline above; kBoardOnTable, on the table; i ≥ 0, held at
  // calibration view i.
  std::optional<int> board_view_;
  std::uint64_t next_sequence_ = 0;  // per stream
  std::uint64_t frames_since_open_ = 0;
  std::chrono::steady_clock::time_point next_due_;
};

// The factory of the backend for a scene already read: `scene_source` names it in logs
// ("config/scenes/lab.toml"). Fails (kInvalidArgument) when the camera's capture
// positions or pixel format do not fit the scene's sensor.
Result<std::unique_ptr<Camera>> make_sim_camera(const CameraOptions& options, const SceneOptions& scene,
                                                const std::string& scene_source);

}  // namespace omnilux
