// A camera, after libcamera's Camera and PipelineHandler: `Camera` is the one final class
// callers hold; it owns the bookkeeping (state machine, frame queue, frame checks, exposure
// tagging, bracket settling) and the acquisition thread, and drives a `CameraBackend`,
// the device side, one implementation per backend (replay, V4L2, Aravis, libcamera, sim).
//
// States: closed -> open() -> opened -> configure() -> configured -> start() ->
// streaming; stop() returns to configured, close() to closed from any state.
//
// Threads.
// - The controlling thread (the one capture thread that owns the camera, docs/DESIGN.md §5)
//   calls every public operation; they are not safe to call concurrently with each other.
// - The acquisition thread, owned by Camera and running between start() and stop(), calls
//   the backend's acquire_frame_device() in a loop, checks each frame and pushes it into
//   the bounded queue (drop oldest, counted). CameraBackend says which hook runs where.
// - stats(), state() and name() may be called from any thread.
//
// Destruction: ~Camera closes the camera, which joins the acquisition thread, before the
// backend is destroyed, so a backend's destructor only frees what it holds.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

#include "core/result.h"
#include "drivers/camera_options.h"
#include "drivers/frame.h"
#include "drivers/frame_queue.h"
#include "drivers/stream_config.h"

namespace omnilux {

enum class CameraState { kClosed, kOpened, kConfigured, kStreaming };
std::string_view camera_state_name(CameraState state);

// What a backend can do; fixed once the device is open.
struct CameraCapabilities {
  // Frames carry the exposure (and gain) the sensor applied, from per-frame metadata.
  // Without it, frames are tagged with the read-back value once the latency has passed.
  bool exposure_metadata = false;
  // Frames after setting the exposure that still carry the old one (sensor pipeline
  // depth), as libcamera's DelayedControls delay. When the backend cannot say which
  // frame first carries a new value, Camera assumes it is the (latency + 2)-th after the
  // last one admitted when it was set: one more than the latency, because the
  // acquisition thread may hold a frame it has not admitted yet.
  int exposure_latency_frames = 0;
  // How far a frame's reported exposure may be from the value the backend applied and
  // still count as taken with it (relative). The default covers rounding between
  // read-back and metadata; a backend whose metadata is the first word on how the
  // sensor rounds (libcamera: whole lines) widens it, staying well below a bracket step.
  double exposure_match_rel = 1e-3;
  bool gain_control = false;
  // The backend puts itself at a capture position (replay, sim); for a physical camera
  // the operator moves it and select_position() only records where it is.
  bool selects_position = false;
  // The backend holds the calibration board at the pose of each calibration view itself
  // (sim); for a physical camera the operator moves the board and
  // select_calibration_view() only notes the view.
  bool poses_board = false;
  // The exposures the device takes, µs (what a bracket is planned within); 0: not known.
  double min_exposure_us = 0;
  double max_exposure_us = 0;
  double max_gain = 0;  // the highest analogue gain; 0: not known
};

// A control value as the device took it.
struct AppliedControl {
  double value = 0;
  std::optional<std::uint64_t> first_sequence;
};

struct BracketOptions {
  // Longest wait for any one frame.
  std::chrono::milliseconds frame_timeout{2000};
  // Frames past the latency that may still carry the old exposure before the bracket
  // fails; they are discarded, never merged.
  int max_settle_frames = 8;
  // When requested, the bracket ends within a poll slice (kCameraStopPoll) with
  // kCancelled: a daemon that stops does not wait out a bracket.
  std::stop_token stop;
};

// How often a bracket's wait for a frame looks at BracketOptions::stop.
inline constexpr std::chrono::milliseconds kCameraStopPoll{50};

// Counters since the camera was created; read from any thread.
struct CameraStats {
  std::uint64_t delivered = 0;      // frames the acquisition thread queued
  std::uint64_t dropped = 0;        // queued frames overwritten by newer ones (slow consumer)
  std::uint64_t lost = 0;           // gaps in the device's sequence numbers
  std::uint64_t invalid = 0;        // frames rejected by the checks (size, format, sequence)
  std::uint64_t discarded = 0;      // bracket frames taken before the exposure took effect
};

class Camera;

// The device side of a Camera: the hooks a backend implements. Only its Camera calls
// them, in the order of its state machine (open_device() before any other, close_device()
// last; configure_device() only with a configuration validate_device() accepted).
//
// Threads.
// - acquire_frame_device() runs on the acquisition thread only, between start_device()
//   and stop_device(): the thread starts after start_device() returns and is joined
//   before stop_device() is called.
// - Every other hook runs on the controlling thread. set_exposure_device(),
//   set_gain_device(), select_position_device(), select_calibration_view_device() and
//   recorded_bracket_device() may run while streaming: the backend makes them safe
//   against a concurrent acquire_frame_device().
// - device_description() also names errors of the acquisition thread: it may run on
//   either thread.
// - The backend is destroyed after its Camera closed it: no hook runs then.
class CameraBackend {
 public:
  CameraBackend() = default;
  virtual ~CameraBackend() = default;
  CameraBackend(const CameraBackend&) = delete;
  CameraBackend& operator=(const CameraBackend&) = delete;

 protected:
  // ---- hooks ----------------------------------------------------------------------------
  virtual Status open_device() = 0;
  virtual void close_device() {}
  // Fills defaults (0 width/height) and adjusts to what the device will really do;
  // returns a failure with the reason when it cannot deliver anything close.
  virtual Status validate_device(StreamConfig& config) const = 0;
  // Applies a validated configuration, including its exposure and gain.
  virtual Status configure_device(const StreamConfig& config) = 0;
  virtual Status start_device() = 0;
  virtual void stop_device() = 0;
  // Blocks until the next frame, a failure, or `stop` is requested; on stop it returns
  // promptly (within about 100 ms) with kCancelled. kTimeout means "no frame yet" and is
  // retried; kInvalidFrame is passed to the consumer and the stream goes on; any other
  // failure ends the stream. The frame needs image, pixel_format, width, height and
  // sequence; the rest is filled in when left 0.
  virtual Result<Frame> acquire_frame_device(const std::stop_token& stop) = 0;
  // Sets the exposure (µs) or gain and returns what the device accepted (read back) and,
  // when the backend knows it, the sequence number of the first frame taken with it.
  virtual Result<AppliedControl> set_exposure_device(double exposure_us) = 0;
  virtual Result<AppliedControl> set_gain_device(double gain);  // default: unsupported control
  virtual Status select_position_device(const CapturePosition& position);  // default: accepted
  virtual Status select_calibration_view_device(int index);  // default: accepted (the operator moves the board)
  virtual std::optional<std::vector<double>> recorded_bracket_device(const std::string& /*tag*/) const {
    return std::nullopt;
  }
  // "replay /data/lab": the backend and its device, for Camera::describe().
  virtual std::string device_description() const;
  // Called once after open_device() succeeded.
  virtual CameraCapabilities query_capabilities() const = 0;

  // ---- what the owning Camera lends its backend; not usable in the constructor ---------
  const CameraOptions& options() const;
  const std::string& name() const;
  CameraState state() const;
  std::string describe() const;
  // A failure whose message starts with describe().
  Failure device_error(ErrorCode code, const std::string& what) const;
  // With backpressure the acquisition thread waits for queue room instead of dropping
  // (a replay served as fast as it is asked for).
  void set_backpressure(bool on);

 private:
  friend class Camera;
  Camera* camera_ = nullptr;  // set by the Camera that takes this backend
};

class Camera final {
 public:
  // `backend` (not null) serves this camera only.
  Camera(CameraOptions options, std::unique_ptr<CameraBackend> backend);
  ~Camera();  // closes, joining the acquisition thread, before the backend is destroyed
  Camera(const Camera&) = delete;
  Camera& operator=(const Camera&) = delete;

  const std::string& name() const { return options_.name; }
  const CameraOptions& options() const { return options_; }
  CameraState state() const { return state_.load(); }
  // "camera 'fisheye' (replay /data/lab)": how errors and logs name the device.
  std::string describe() const;
  // For what only the backend knows (aravis_transport_stats()).
  const CameraBackend& backend() const { return *backend_; }

  Status open();
  // Negotiation without side effects; the camera must be open.
  ConfigCheck validate(const StreamConfig& requested) const;
  // Validates, refuses Invalid (kUnsupported naming the reason), applies Valid or Adjusted
  // (logged) and leaves the camera configured. Allowed when opened or configured.
  Status configure(const StreamConfig& requested);
  // open() then configure() with the stream the options ask for.
  Status open_and_configure();
  const StreamConfig& configuration() const { return configured_; }
  CameraCapabilities capabilities() const { return capabilities_; }

  Status start();
  void stop();   // no-op unless streaming
  void close();  // stops first; no-op when closed

  // The oldest queued frame (streaming only). Errors: kTimeout when none comes within
  // `timeout`; kInvalidFrame for a frame that failed its checks (the stream goes on);
  // kDisconnected or another code once the device failed (every later call too).
  Result<Frame> next_frame(std::chrono::milliseconds timeout);

  // Sets the streaming exposure / gain (configured or streaming). The device may round
  // them; frames report what was applied.
  Status set_exposure(double exposure_us);
  Status set_gain(double gain);

  // One frame per exposure, in order, each tagged with the exposure actually applied.
  // Frames taken before a requested exposure took effect (within the latency, or still
  // reporting the old value in their metadata) are discarded, never merged. Exposures
  // must be positive and strictly increasing. When configured, streams just for the
  // bracket; when streaming, the stream goes on and its exposure is restored after.
  Result<std::vector<Frame>> capture_bracket(const std::vector<double>& exposures_us,
                                             const BracketOptions& bracket = {});

  // Moves to (sim, replay) or records (physical cameras) a capture position of the
  // options, "C1" or "C2". Camera must be open.
  Status select_position(const std::string& tag);
  const CapturePosition* position() const;

  // The calibration board for view `index` (0, 1, ...) of a multi-view calibration of a
  // viewport camera: a camera that poses the board (capabilities().poses_board, the sim)
  // holds it at that view's pose from its next frame on; a physical camera accepts and
  // does nothing (the operator moves the board). kBoardOnTable puts the board back on the
  // table, for the calibration frame. kInvalidArgument for an index below
  // kBoardOnTable; a fisheye camera refuses (kUnsupported). Camera must be open.
  static constexpr int kBoardOnTable = -1;
  Status select_calibration_view(int index);

  // A camera that replays what was recorded has its bracket at capture position `tag`
  // already: its exposures, increasing. nullopt for a camera that takes any exposure
  // asked for (a bracket is then configured or planned). Camera must be open.
  std::optional<std::vector<double>> recorded_bracket(const std::string& tag) const;

  CameraStats stats() const;
  // Frames the queue holds before it drops the oldest; at least 1.
  static constexpr std::size_t kDefaultQueueFrames = 4;
  void set_queue_capacity(std::size_t frames) { queue_.set_capacity(frames); }

 private:
  // The exposure and gain in effect from a frame on, as DelayedControls keeps them.
  struct ControlEpoch {
    std::uint64_t id = 0;
    // The first device sequence number it applies to; until the stream's first frame
    // arrives (not anchored), the number of frames after that first one.
    std::uint64_t first_sequence = 0;
    bool anchored = false;
    double requested_exposure_us = 0;
    double exposure_us = 0;
    double gain = 0;
  };

  friend class CameraBackend;  // lends it device_error() and the queue's backpressure

  Status require_state(std::initializer_list<CameraState> allowed, std::string_view operation) const;
  // A failure whose message starts with describe().
  Failure device_error(ErrorCode code, const std::string& what) const;
  // Prefixes describe() unless the message already names this camera.
  Failure named(Failure failure) const;
  // Sets the exposure on the device and records the epoch from which frames carry it.
  Result<ControlEpoch> apply_exposure(double requested_us);
  // Records a new epoch (epochs_mutex_ held): from the backend's exact sequence, or
  // conservatively after the frames that may be in flight.
  void push_epoch(ControlEpoch epoch, std::optional<std::uint64_t> exact_first_sequence);
  // The first sequence of epoch `id`, once anchored.
  std::optional<std::uint64_t> epoch_start(std::uint64_t id) const;
  void acquisition_loop(const std::stop_token& stop);
  // Checks a frame from the device and fills what it left out; acquisition thread.
  Result<Frame> admit(Result<Frame> acquired);
  // next_frame() within bracket.frame_timeout, looking at bracket.stop between slices.
  Result<Frame> next_bracket_frame(const BracketOptions& bracket);
  Result<Frame> take_bracket_frame(const ControlEpoch& epoch, const BracketOptions& bracket);

  const CameraOptions options_;
  // Declared before the queue and the thread, so it is destroyed after them.
  const std::unique_ptr<CameraBackend> backend_;
  std::atomic<CameraState> state_{CameraState::kClosed};
  CameraCapabilities capabilities_;
  StreamConfig configured_;
  std::optional<std::size_t> position_index_;
  FrameQueue queue_{kDefaultQueueFrames};
  std::jthread acquisition_;

  mutable std::mutex epochs_mutex_;  // guards the three below
  std::vector<ControlEpoch> epochs_;  // ordered by first_sequence, never empty once configured
  std::optional<std::uint64_t> last_sequence_;  // of the last frame admitted in this stream
  std::uint64_t next_epoch_id_ = 0;

  std::atomic<std::uint64_t> delivered_{0}, lost_{0}, invalid_{0}, discarded_{0};
};

}  // namespace omnilux
