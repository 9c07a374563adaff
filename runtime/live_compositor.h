// The live path (docs/DESIGN.md §3, §5): the compositor thread takes viewport frames from the
// bounded queue the viewport's capture thread fills (drop oldest, counted), applies the
// current map state, and hands each composite to the outputs. It sends the systemd
// watchdog ping every turn and a STATUS= line at the first composite. With no new frame (a
// stale camera) it keeps the last composite on show, and re-composites the last live
// frame when a new map state is published. It notes when each state is first shown
// (PublishedMap::shown_ns), for the builder's latency.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <stop_token>
#include <thread>
#include <vector>

#include "drivers/frame_queue.h"
#include "runtime/composite_slot.h"
#include "runtime/error_log.h"
#include "runtime/latency_stats.h"
#include "runtime/map_slot.h"
#include "runtime/service_notifier.h"
#include "runtime/worker_thread.h"

namespace omnilux {

class CompositeSink {
 public:
  virtual ~CompositeSink() = default;
  // LiveCompositor thread, every composite. Must not block: heavy work (encoding, writing)
  // goes to a thread of the sink's own.
  virtual void consume(const std::shared_ptr<const Composite>& composite) = 0;
};

struct LiveCompositorOptions {
  // Stop after this many composites with layers applied; 0: run until stopped.
  std::uint64_t max_frames = 0;
  // Longest wait for a frame per turn; bounds watchdog pings and stop latency.
  std::chrono::milliseconds poll{100};
};

struct LiveCompositorStatus {
  std::uint64_t composites = 0;   // every frame shown
  std::uint64_t with_layers = 0;  // of which with the virtual objects
  std::uint64_t failed = 0;       // frames the map state could not composite (shown as is)
  std::uint64_t unusable = 0;     // frames that could not be converted
  std::uint64_t recomposited = 0;  // the last frame again, for a new map on a stale camera
  std::uint64_t input_dropped = 0;  // frames the queue dropped because the compositor lagged
  LatencySummary latency;
  bool finished = false;  // max_frames reached
};

class LiveCompositor {
 public:
  LiveCompositor(FrameQueue& input, const MapSlot& maps, CompositeSlot& output, ServiceNotifier& notifier,
             ErrorLog& errors, LiveCompositorOptions options);
  ~LiveCompositor();

  // Any thread: the sinks of the next composites.
  void set_sinks(std::vector<std::shared_ptr<CompositeSink>> sinks);
  // Called once, on the compositor thread, when max_frames is reached.
  void set_on_finished(std::function<void()> on_finished);

  void start();
  void request_stop();
  void join();
  // Joins if the thread ends by `deadline`; false if it is still running.
  bool join_until(std::chrono::steady_clock::time_point deadline) { return thread_.join_until(deadline); }

  LiveCompositorStatus status() const;
  const LatencyStats& latency() const { return latency_; }

 private:
  void run(const std::stop_token& stop);
  // Composites `raw` (BGR8) with `map` and publishes it. Returns whether layers were applied.
  bool show(const cv::Mat& raw, std::uint64_t sequence, std::int64_t frame_ns,
            const std::shared_ptr<const PublishedMap>& map);

  FrameQueue& input_;
  const MapSlot& maps_;
  CompositeSlot& output_;
  ServiceNotifier& notifier_;
  ErrorLog& errors_;
  const LiveCompositorOptions options_;
  LatencyStats latency_;

  std::atomic<std::shared_ptr<const std::vector<std::shared_ptr<CompositeSink>>>> sinks_;
  std::function<void()> on_finished_;

  // LiveCompositor thread only.
  cv::Mat last_raw_;
  std::uint64_t last_sequence_ = 0;
  std::int64_t last_frame_ns_ = 0;
  std::uint64_t last_generation_ = 0;
  std::uint64_t stamped_generation_ = 0;  // the last state whose first showing was noted
  std::uint64_t index_ = 0;

  mutable std::mutex mutex_;
  LiveCompositorStatus status_;

  WorkerThread thread_;
};

}  // namespace omnilux
