#include "runtime/live_compositor.h"

#include "app/frame_convert.h"
#include "core/log.h"

namespace omnilux {

namespace {

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// The first failure of a kind, then every hundredth: a broken state must not flood the log.
bool worth_reporting(std::uint64_t count) { return count == 1 || count % 100 == 0; }

}  // namespace

LiveCompositor::LiveCompositor(FrameQueue& input, const MapSlot& maps, CompositeSlot& output, ServiceNotifier& notifier,
                       ErrorLog& errors, LiveCompositorOptions options)
    : input_(input), maps_(maps), output_(output), notifier_(notifier), errors_(errors), options_(options) {
  sinks_.store(std::make_shared<const std::vector<std::shared_ptr<CompositeSink>>>());
}

LiveCompositor::~LiveCompositor() {
  request_stop();
  join();
}

void LiveCompositor::set_sinks(std::vector<std::shared_ptr<CompositeSink>> sinks) {
  sinks_.store(std::make_shared<const std::vector<std::shared_ptr<CompositeSink>>>(std::move(sinks)));
}

void LiveCompositor::set_on_finished(std::function<void()> on_finished) { on_finished_ = std::move(on_finished); }

void LiveCompositor::start() {
  if (thread_.running()) return;
  thread_.start([this](const std::stop_token& stop) { run(stop); });
}

void LiveCompositor::request_stop() {
  thread_.request_stop();
}

void LiveCompositor::join() {
  thread_.join();
}

LiveCompositorStatus LiveCompositor::status() const {
  LiveCompositorStatus s;
  {
    std::lock_guard lock(mutex_);
    s = status_;
  }
  s.input_dropped = input_.dropped();
  s.latency = latency_.summary();
  return s;
}

bool LiveCompositor::show(const cv::Mat& raw, std::uint64_t sequence, std::int64_t frame_ns,
                      const std::shared_ptr<const PublishedMap>& map) {
  auto composite = std::make_shared<Composite>();
  composite->frame_sequence = sequence;
  composite->frame_ns = frame_ns;
  composite->raw = raw;  // shared, not copied: the compositor never writes a frame it has shown
  if (map && map->state) {
    // Out of place: the composite is written once, not copied from the frame first.
    const Status s = map->state->composite(raw, composite->image);
    if (s) {
      composite->with_layers = true;
      composite->map_generation = map->generation;
      composite->linear_lut = map->state->linear_lut();
    } else {
      std::uint64_t failed = 0;
      {
        std::lock_guard lock(mutex_);
        failed = ++status_.failed;
      }
      if (worth_reporting(failed)) {
        errors_.report("compositor", "map generation " + std::to_string(map->generation) +
                                         " failed to composite, showing the live frame: " + s.error().message);
      }
      composite->image = raw.clone();  // not the state's output, which may be partial
    }
  } else {
    composite->image = raw.clone();
  }
  composite->index = ++index_;
  composite->done_ns = steady_ns();
  last_generation_ = map ? map->generation : 0;

  std::shared_ptr<const Composite> shared = composite;
  output_.publish(shared);
  // Held in a name: a range-for over `*sinks_.load()` would drop the temporary owner
  // before the loop, and a concurrent set_sinks() would free the vector under it.
  const auto sinks = sinks_.load();
  for (const auto& sink : *sinks) sink->consume(shared);
  // The first composite a state reaches the outputs with: the end of the builder's latency.
  if (shared->with_layers && map->generation != stamped_generation_) {
    stamped_generation_ = map->generation;
    std::int64_t unset = 0;
    if (map->shown_ns) map->shown_ns->compare_exchange_strong(unset, steady_ns(), std::memory_order_acq_rel);
  }
  {
    std::lock_guard lock(mutex_);
    ++status_.composites;
    if (shared->with_layers) ++status_.with_layers;
  }
  if (index_ == 1) {
    notifier_.status("live: first frame composited");
    module_logger("daemon")->info("first frame composited ({})", shared->with_layers ? "with the map" : "no map yet");
  }
  return shared->with_layers;
}

void LiveCompositor::run(const std::stop_token& stop) {
  std::uint64_t with_layers = 0;
  while (!stop.stop_requested()) {
    notifier_.watchdog();
    std::optional<Result<Frame>> entry = input_.pop(options_.poll);
    const std::shared_ptr<const PublishedMap> map = maps_.current();
    if (!entry) {
      // No frame: the camera is stale or slow. A new map still shows, on the last frame.
      if (!last_raw_.empty() && map && map->generation != last_generation_) {
        show(last_raw_, last_sequence_, last_frame_ns_, map);
        std::lock_guard lock(mutex_);
        ++status_.recomposited;
      }
      continue;
    }
    if (!entry->ok()) {
      if (entry->error().code != ErrorCode::kCancelled) {
        errors_.report("compositor", "viewport queue: " + entry->error().message, true);
      }
      continue;
    }
    const Frame& frame = entry->value();
    Result<cv::Mat> bgr = to_bgr8(frame.image, frame.pixel_format);
    if (!bgr) {
      std::uint64_t unusable = 0;
      {
        std::lock_guard lock(mutex_);
        unusable = ++status_.unusable;
      }
      if (worth_reporting(unusable)) errors_.report("compositor", "frame " + std::to_string(frame.sequence) + ": " + bgr.error().message);
      continue;
    }
    last_raw_ = std::move(bgr).value();
    last_sequence_ = frame.sequence;
    last_frame_ns_ = frame.timestamp_ns;
    const bool layered = show(last_raw_, frame.sequence, frame.timestamp_ns, map);
    const std::int64_t now = steady_ns();
    if (frame.timestamp_ns > 0 && frame.timestamp_ns <= now) latency_.add(1e-9 * static_cast<double>(now - frame.timestamp_ns), now);

    if (layered && options_.max_frames > 0 && ++with_layers >= options_.max_frames) {
      {
        std::lock_guard lock(mutex_);
        status_.finished = true;
      }
      module_logger("daemon")->info("{} frames composited with the map: done", with_layers);
      if (on_finished_) on_finished_();
      break;
    }
  }
}

}  // namespace omnilux
