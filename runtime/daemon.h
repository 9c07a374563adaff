// The running appliance: the threads of docs/DESIGN.md §5 assembled from one RigConfig, the
// persisted state, the outputs and the control API, with reload and bounded shutdown.
//
//   camera workers ──viewport frames──► FrameQueue (drop oldest) ──► LiveCompositor ──► outputs
//        ▲ brackets, metering                                          ▲ MapSlot (atomic swap)
//        └──────────────────────────── MapBuilder ─── MapPipeline ─────┘ ──► StateStore
//
// Threads: the caller's (start, stop, reload, the window), one per camera, the
// compositor, the map builder, the files writers and the HTTP server's pool. Public
// methods may be called from any thread unless they say otherwise.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/map_pipeline.h"
#include "config/rig_config.h"
#include "drivers/camera_registry.h"
#include "drivers/frame_queue.h"
#include "pipeline/map/fisheye_camera.h"
#include "runtime/camera_worker.h"
#include "runtime/composite_slot.h"
#include "runtime/control_server.h"
#include "runtime/error_log.h"
#include "runtime/files_output.h"
#include "runtime/live_compositor.h"
#include "runtime/map_builder.h"
#include "runtime/map_slot.h"
#include "runtime/metrics_history.h"
#include "runtime/service_notifier.h"
#include "runtime/state_store.h"
#include "runtime/status.h"

namespace omnilux {

struct RuntimeOptions {
  std::filesystem::path config_file;  // for /status and relative paths
  // Stop after this many frames composited with the map; 0: run until stopped.
  std::uint64_t max_frames = 0;
  bool startup_rebuild = true;
  bool load_state = true;  // start from the persisted state when there is one
  std::chrono::milliseconds metering_interval{2000};
  CameraWorkerOptions camera;
  std::size_t viewport_queue_frames = 2;
  // Overrides [daemon] http_listen's port (tests use 0: any free port); -1 keeps it.
  int http_port = -1;
};

struct RuntimeDependencies {
  CameraFactory make_camera = omnilux::make_camera;
  PipelineFactory make_pipeline;  // required
};

class Daemon final : public ControlHandler, private CaptureRig {
 public:
  // `config` is validated and has its paths resolved (with_resolved_paths).
  Daemon(RigConfig config, RuntimeOptions options, RuntimeDependencies dependencies);
  ~Daemon() override;  // stop() with the default budget
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  // Loads the persisted state, starts the threads, the outputs and the control API, and
  // asks for the start-up rebuild. Fails (and starts nothing) when the pipeline cannot
  // be built for the config, the state folder cannot be made, or the control API cannot
  // listen.
  Status start();

  // Stops everything within `budget`. False when some thread was still running at the
  // deadline: it is left behind, and the process must exit without unwinding (_exit).
  bool stop(std::chrono::milliseconds budget = std::chrono::milliseconds(2000));

  // Applies a new validated, resolved config: restarts only the cameras and outputs
  // whose options changed, re-renders or rebuilds the map when what it depends on
  // changed. On failure (the new pipeline cannot be built) nothing changes.
  Status reload(const RigConfig& config);

  // Records a reload that failed before it reached reload() (the file did not parse or
  // validate); the running config stays.
  void reload_failed(const std::string& why);

  RigConfig config() const;

  // True once the run is over by itself: max_frames reached, or (with max_frames) a
  // rebuild failed while there is no map. exit_status() is then 0, or 2 when that
  // rebuild failed on bad input and 1 when it failed at run time.
  bool finished() const { return finished_.load(); }
  int exit_status() const { return exit_status_.load(); }
  // Why a run that finished by itself failed (one line); empty when it did not.
  std::string exit_reason() const {
    std::lock_guard lock(finished_mutex_);
    return exit_reason_;
  }
  // Waits until finished() or `timeout`; returns finished().
  bool wait_finished(std::chrono::milliseconds timeout) const;

  int http_port() const;
  const MapSlot& maps() const { return maps_; }
  ErrorLog& errors() { return errors_; }
  ServiceNotifier& notifier() { return notifier_; }
  const LiveCompositor& compositor() const { return *compositor_; }
  MapBuilderStatus builder_status() const { return builder_->status(); }
  std::vector<CameraWorkerStatus> camera_status() const;

  // ControlHandler (HTTP threads).
  // Any thread: what the daemon is doing now, as GET /status and GET /metrics show it.
  StatusSnapshot snapshot();
  nlohmann::json status() override;
  std::string metrics() override;
  nlohmann::json history() override { return history_.json(); }
  nlohmann::json request_rebuild() override;
  Result<std::vector<std::string>> save_composite() override;
  const CompositeSlot& composites() override { return composites_; }
  Result<MapImage> map_image(MapView view) override;
  Result<MapProbe> probe(double x, double y) override;

  // A one-line summary for systemd's STATUS= and the log.
  std::string status_line() const;

 private:
  // CaptureRig (map builder thread).
  Result<std::vector<FisheyeBracket>> capture(const std::stop_token& stop, const ProgressFn& progress) override;
  std::vector<std::string> extra_positions() override;
  Result<FisheyeBracket> capture_position(const std::string& tag, const std::stop_token& stop) override;
  std::optional<double> meter(const std::stop_token& stop) override;
  std::shared_ptr<const Frame> viewport_frame() override;
  Result<Frame> board_frame(const std::stop_token& stop) override;

  std::shared_ptr<CameraWorker> make_worker(const CameraOptions& options);
  // Every fisheye capture position with the camera that takes it, by tag.
  std::vector<std::pair<CapturePosition, std::shared_ptr<CameraWorker>>> capture_positions() const;
  // How a bracket of this fisheye camera is planned: [hdr] and its lens's field within
  // map.theta_max_deg (kept per lens; map builder thread).
  Result<BracketPlanning> bracket_planning(const CameraOptions& fisheye, const RigConfig& config);
  std::vector<std::shared_ptr<CameraWorker>> workers() const;
  Status start_http(const RigConfig& config);
  void build_outputs(const RigConfig& config, const RigConfig* previous);
  MapBuilderOptions builder_options(const RigConfig& config) const;
  void load_state(MapPipeline& pipeline);
  void finish(int status, const std::string& why = {});
  // history_thread_: a sample of the live path every second until stopped.
  void sample_history(const std::stop_token& stop);

  RuntimeOptions options_;
  RuntimeDependencies dependencies_;

  mutable std::mutex config_mutex_;
  RigConfig config_;

  ErrorLog errors_;
  ServiceNotifier notifier_;
  MapSlot maps_;
  CompositeSlot composites_;
  FrameQueue viewport_queue_;
  std::atomic<std::shared_ptr<const Frame>> latest_viewport_;

  mutable std::mutex workers_mutex_;
  std::map<std::string, std::shared_ptr<CameraWorker>> workers_;

  // The lens field masks bracket_planning made, by lens and θ_max; the middle exposure
  // of each fisheye camera's last bracket, where the light meter reads (map builder thread).
  std::vector<std::pair<std::pair<FisheyeIntrinsics, double>, cv::Mat>> field_masks_;
  std::map<std::string, double> metering_exposure_us_;

  std::optional<StateLock> state_lock_;  // held from start() until the daemon is destroyed
  std::shared_ptr<StateStore> store_;
  std::unique_ptr<LiveCompositor> compositor_;
  std::unique_ptr<MapBuilder> builder_;

  mutable std::mutex outputs_mutex_;
  std::vector<std::shared_ptr<FilesOutput>> files_;
  std::unique_ptr<ControlServer> http_;

  // The live path's last minutes, sampled once a second by history_thread_.
  MetricsHistory history_;
  std::jthread history_thread_;

  std::atomic<bool> started_{false};
  std::atomic<bool> stopped_{false};
  std::atomic<bool> finished_{false};
  std::atomic<int> exit_status_{0};
  std::string exit_reason_;  // finished_mutex_
  mutable std::mutex finished_mutex_;
  mutable std::condition_variable finished_cv_;

  std::chrono::steady_clock::time_point started_at_;
  std::int64_t config_loaded_unix_ms_ = 0;
  std::uint64_t reloads_ok_ = 0;       // config_mutex_
  std::uint64_t reloads_failed_ = 0;   // config_mutex_
  std::string last_reload_error_;      // config_mutex_
};

}  // namespace omnilux
