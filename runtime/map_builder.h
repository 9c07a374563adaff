// The map builder (docs/DESIGN.md §5): one worker thread that, when triggered, takes fisheye
// brackets at C1 and C2, runs the pipeline, publishes the new map state with an atomic
// swap and saves it. The live feed never waits for it.
//
// Triggers: start-up, every [map] rebuild_interval_s, a change of light (the metering
// reading of light_meter.h), a request (POST /rebuild), and a config reload (a
// re-render when only objects or render options changed). A request while a build runs
// queues one more; further requests join that one.
//
// A build whose pipeline can relight the layers in use under the new light publishes
// that interim state at once (not saved), then its full one, which replaces it. The
// latency from the end of the bracket capture to the first composite with each is in
// the job's record.
//
// A failed build keeps the map in use, is reported (/status, the log, the error list)
// and the next trigger tries again. Nothing the pipeline does, not even an exception,
// leaves this thread.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <stop_token>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "app/map_pipeline.h"
#include "runtime/error_log.h"
#include "runtime/light_meter.h"
#include "runtime/map_slot.h"
#include "runtime/service_notifier.h"
#include "runtime/state_store.h"
#include "runtime/worker_thread.h"

namespace omnilux {

// What the map builder needs of the rig; the daemon implements it with its camera
// workers. Called on the map builder's thread.
class CaptureRig {
 public:
  virtual ~CaptureRig() = default;
  // The brackets at C1 and C2, in that order. kCancelled soon after `stop`.
  virtual Result<std::vector<FisheyeBracket>> capture(const std::stop_token& stop, const ProgressFn& progress) = 0;
  // The further capture positions the rig has (C3 ...), in order; none by default.
  virtual std::vector<std::string> extra_positions() { return {}; }
  // The bracket at one of them; kNotFound for a position the rig does not have.
  virtual Result<FisheyeBracket> capture_position(const std::string& tag, const std::stop_token& /*stop*/) {
    return fail(ErrorCode::kNotFound, "the rig has no capture position " + tag);
  }
  // A metering reading (mean log-radiance); nullopt when none can be had now.
  virtual std::optional<double> meter(const std::stop_token& stop) = 0;
  // The newest live viewport frame; null before the first.
  virtual std::shared_ptr<const Frame> viewport_frame() = 0;
  // A live viewport frame of the board auto-exposed for it; kUnsupported when the rig
  // has none to give (the default).
  virtual Result<Frame> board_frame(const std::stop_token& /*stop*/) {
    return fail(ErrorCode::kUnsupported, "this rig takes no frame of the board");
  }
};

struct MapBuilderOptions {
  double rebuild_interval_s = 0;      // 0: no periodic rebuild
  double light_change_threshold = 0.2;  // <= 0: no light-change trigger
  std::chrono::milliseconds metering_interval{2000};
  int light_confirmations = 2;
};

struct RebuildRecord {
  std::string kind;     // "build" or "rerender"
  std::string trigger;  // "startup", "interval", "light", "request", "config"
  std::int64_t started_unix_ms = 0;
  double duration_s = 0;
  bool ok = false;
  std::string error;
  // What kind of failure it was: kInvalidInput (a recording, frame, calibration or mesh
  // file that cannot be used) tells bad input from a failure at run time.
  ErrorCode error_code = ErrorCode::kRuntime;
  nlohmann::json summary;  // the new state's summary when ok
  std::uint64_t generation = 0;  // the map generation it published
  std::uint64_t saved_generation = 0;  // the state generation on disk; 0 not saved
  // A build that relit the layers first: the interim state's generation (0: none), the
  // relight's own time and its estimated relative error (its summary's layers section).
  std::uint64_t interim_generation = 0;
  std::optional<double> relight_ms;
  std::optional<double> relight_estimated_rel_error;
  // From the end of the build's bracket capture to the first composite the compositor
  // emitted with the interim (relit) state and with the full one; set by status() once
  // shown, so unset until then (and for re-renders, which capture nothing).
  std::optional<double> relight_latency_s;
  std::optional<double> full_latency_s;
  // What those are measured from: steady-clock ns, and the states' shown-time cells
  // (PublishedMap::shown_ns).
  std::int64_t capture_end_ns = 0;
  std::shared_ptr<const std::atomic<std::int64_t>> interim_shown_ns;
  std::shared_ptr<const std::atomic<std::int64_t>> full_shown_ns;
};

struct MapBuilderStatus {
  bool running = false;
  std::string kind;
  std::string trigger;
  std::string phase;
  double fraction = 0;
  double elapsed_s = 0;
  bool queued = false;  // another job waits
  std::uint64_t builds_ok = 0;
  std::uint64_t builds_failed = 0;
  std::uint64_t relit = 0;                  // interim (relit) states published
  std::uint64_t interim_generation = 0;     // the running job's interim state; 0: none yet
  std::optional<RebuildRecord> last;     // the last one that ended, ok or not
  std::optional<RebuildRecord> last_ok;  // the last that succeeded
  std::optional<double> light_baseline;
  std::optional<double> light_last;
};

// The map builder's thread runs at this nice value (and the render threads it starts
// with it): under load the scheduler gives the live compositor about ten times its
// share of a core.
inline constexpr int kBuilderNice = 10;

class MapBuilder {
 public:
  enum class Job { kBuild, kRerender };

  MapBuilder(CaptureRig& rig, MapSlot& maps, ErrorLog& errors, ServiceNotifier& notifier, MapBuilderOptions options);
  ~MapBuilder();

  // Any thread. The pipeline (and state store) the next job uses.
  void set_pipeline(std::shared_ptr<MapPipeline> pipeline);
  void set_store(std::shared_ptr<StateStore> store);
  void set_options(MapBuilderOptions options);
  // Called on the builder thread after a failed job (for runs that cannot go on).
  void set_on_failure(std::function<void(const RebuildRecord&)> on_failure);

  void start();
  void request_stop();
  void join();
  // Joins if the thread ends by `deadline`; false if it is still running.
  bool join_until(std::chrono::steady_clock::time_point deadline) { return thread_.join_until(deadline); }

  // Any thread: asks for a job. A build supersedes a queued re-render.
  // {"accepted": true, "queued": bool, "running": bool, "trigger": ...}
  nlohmann::json request(Job job, const std::string& trigger);

  MapBuilderStatus status() const;

 private:
  void run(const std::stop_token& stop);
  void execute(Job job, const std::string& trigger, const std::stop_token& stop);
  void publish_interim(std::shared_ptr<const MapState> state, RebuildRecord& record);
  void progress(const std::string& phase, double fraction);
  void take_metering(const std::stop_token& stop, bool rebase);

  CaptureRig& rig_;
  MapSlot& maps_;
  ErrorLog& errors_;
  ServiceNotifier& notifier_;

  mutable std::mutex mutex_;
  std::condition_variable_any wake_;
  MapBuilderOptions options_;
  std::shared_ptr<MapPipeline> pipeline_;
  std::shared_ptr<StateStore> store_;
  std::function<void(const RebuildRecord&)> on_failure_;
  std::optional<std::pair<Job, std::string>> queued_;
  bool options_changed_ = false;
  MapBuilderStatus status_;
  std::chrono::steady_clock::time_point job_started_{};

  LightChangeDetector detector_;  // builder thread only

  WorkerThread thread_;
};

}  // namespace omnilux
