// One camera and the thread that owns it (docs/DESIGN.md §5). Every call into the driver happens
// on this thread. A viewport camera streams: each frame goes to the frame handler (the
// compositor's queue). A fisheye camera stays configured and serves bracket requests
// that other threads post, each answered through a future.
//
// A camera that fails to open, or fails while running (disconnected, a stream error),
// is closed and opened again with exponential backoff; meanwhile requests fail at once
// with kDisconnected and status() says the camera is reconnecting and, for a viewport,
// stale. Nothing here throws across the thread boundary.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <optional>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

#include "core/result.h"
#include "drivers/camera.h"
#include "drivers/camera_registry.h"
#include "runtime/bracket_capture.h"
#include "runtime/error_log.h"
#include "runtime/worker_thread.h"

namespace omnilux {

enum class CameraLink { kStarting, kLive, kReconnecting, kStopped };
std::string_view camera_link_name(CameraLink link);

struct CameraWorkerOptions {
  std::chrono::milliseconds backoff_initial{250};
  std::chrono::milliseconds backoff_max{5000};
  // How long one wait for a streamed frame lasts; bounds how late a stop is noticed.
  std::chrono::milliseconds frame_poll{100};
  // A viewport with no frame for this long is stale; 0: five frame periods, at least 0.5 s.
  std::chrono::milliseconds stale_after{0};
  BracketOptions bracket{std::chrono::milliseconds(1000), 8, {}};
};

struct CameraWorkerStatus {
  std::string name;
  CameraRole role = CameraRole::kViewport;
  DriverKind driver = DriverKind::kReplay;
  CameraLink link = CameraLink::kStarting;
  bool stale = true;             // viewport: no recent frame (always false for fisheye)
  double last_frame_age_s = -1;  // -1 before the first frame
  std::uint64_t frames = 0;      // frames handed on (viewport) or captured (fisheye)
  std::uint64_t invalid = 0;     // frames that failed the driver's checks
  std::uint64_t reconnects = 0;  // successful opens after the first
  CameraStats counters;          // the driver's counters, summed over reconnects
  std::string last_error;
  std::string position;          // fisheye: the tag it was last put at
};

class CameraWorker {
 public:
  // Called on the worker thread with every streamed frame (viewport cameras only).
  using FrameHandler = std::function<void(Frame&& frame)>;

  CameraWorker(CameraOptions options, CameraFactory factory, CameraWorkerOptions worker_options,
               FrameHandler on_frame, ErrorLog& errors);
  ~CameraWorker();  // stop() then join()
  CameraWorker(const CameraWorker&) = delete;
  CameraWorker& operator=(const CameraWorker&) = delete;

  void start();
  // Asks the thread to stop: it finishes the driver call in progress (at most a frame
  // poll; a bracket in progress ends within kCameraStopPoll with kCancelled), fails
  // pending requests with kCancelled and closes the camera.
  void request_stop();
  void join();
  // Joins if the thread ends by `deadline`; false if it is still running.
  bool join_until(std::chrono::steady_clock::time_point deadline) { return thread_.join_until(deadline); }

  const CameraOptions& options() const { return options_; }
  CameraWorkerStatus status() const;

  // From any thread: a bracket at capture position `tag` (bracket_capture.h: recorded,
  // configured, or planned with `planning`). Taken in the order posted.
  std::future<Result<TakenBracket>> capture_bracket(const std::string& tag, BracketPlanning planning = {});
  // From any thread: a frame of the board auto-exposed for it (bracket_capture.h), for
  // a viewport's calibration.
  std::future<Result<AutoExposedFrame>> auto_exposed_frame();
  // From any thread: one frame at `exposure_us` (a bracket of one), for the light meter.
  std::future<Result<Frame>> metering_frame(double exposure_us);

 private:
  using Task = std::function<void(Camera* camera)>;  // camera null: not connected / stopping

  void run(const std::stop_token& stop);
  bool connect(const std::stop_token& stop);
  void disconnect(const Failure& why);
  void wait_backoff(const std::stop_token& stop);
  void run_tasks(Camera* camera);
  void post(Task task);
  std::chrono::milliseconds stale_after() const;
  // After a task failed: a failure of the device (not of the request) means reconnect.
  void after_task_failure(const Failure& failure);
  // Why a request cannot be served now: kDisconnected, or kCancelled once stopped.
  Failure unavailable() const;

  const CameraOptions options_;
  const CameraFactory factory_;
  const CameraWorkerOptions worker_options_;
  const FrameHandler on_frame_;
  ErrorLog& errors_;

  std::unique_ptr<Camera> camera_;  // worker thread only
  BracketOptions bracket_;          // worker thread only: the options' with the thread's stop token
  std::chrono::milliseconds backoff_;
  std::optional<Failure> pending_disconnect_;  // set by a task, acted on by the loop
  std::string reported_error_;                 // the last failure reported, not to repeat it

  mutable std::mutex mutex_;  // guards what follows
  std::condition_variable_any wake_;
  std::deque<Task> tasks_;
  CameraWorkerStatus status_;
  CameraStats retired_stats_;  // of camera objects replaced after a failure
  std::chrono::steady_clock::time_point last_frame_{};
  bool any_frame_ = false;

  WorkerThread thread_;
};

}  // namespace omnilux
