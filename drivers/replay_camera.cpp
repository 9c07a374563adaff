#include "drivers/replay_camera.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <map>
#include <mutex>
#include <optional>

#include <fmt/format.h>

#include "core/log.h"
#include "core/strings.h"
#include "drivers/recording.h"

namespace omnilux {
namespace {

using Clock = std::chrono::steady_clock;

// A configured exposure and a recorded one are the same setting when they agree to far
// better than any bracket step; configs and manifests both carry decimal microseconds.
constexpr double kSameExposureRel = 1e-6;
// Decoded images kept per camera: a whole bracket of both positions, or a second of
// viewport frames at 16 fps, without holding a long recording in memory.
constexpr std::size_t kImageCacheFrames = 16;

bool same_exposure(double a, double b) { return std::abs(a - b) <= kSameExposureRel * std::max(a, b); }

std::string exposure_list(const std::vector<double>& exposures) {
  std::vector<std::string> parts;
  for (double e : exposures) parts.push_back(fmt::format("{}", e));
  return join(parts, ", ") + " us";
}

// The light timeline of one recording as its replay cameras in this process play it.
class ReplayTimeline {
 public:
  ReplayTimeline(std::string name, std::vector<RecordedState> states, double start_s)
      : name_(std::move(name)), states_(std::move(states)), start_(Clock::now()), start_s_(start_s),
        since_(states_.size()) {
    since_[0] = start_;
    update(start_);
  }

  // The state now.
  int current() {
    std::lock_guard lock(mutex_);
    return update(Clock::now());
  }
  // The state of the next viewport frame, counted as streamed.
  int next_viewport_frame() {
    std::lock_guard lock(mutex_);
    const int state = update(Clock::now());
    ++viewport_frames_;
    return state;
  }
  std::optional<Clock::time_point> since(int state) {
    std::lock_guard lock(mutex_);
    update(Clock::now());
    if (state < 0 || static_cast<std::size_t>(state) >= since_.size()) return std::nullopt;
    return since_[state];
  }

 private:
  // mutex_ held. States only advance.
  int update(Clock::time_point now) {
    const double t_s = start_s_ + std::chrono::duration<double>(now - start_).count();
    while (static_cast<std::size_t>(state_) + 1 < states_.size()) {
      const RecordedState& next = states_[state_ + 1];
      if (next.at_s ? *next.at_s > t_s : *next.at_frame > viewport_frames_) break;
      ++state_;
      const auto at = next.at_s ? start_ + std::chrono::duration_cast<Clock::duration>(
                                               std::chrono::duration<double>(std::max(0.0, *next.at_s - start_s_)))
                                : now;
      since_[state_] = at;
      if (next.at_s) {
        module_logger("drivers")->info("replay {}: light state {} from t = {:.1f} s", name_, state_, *next.at_s);
      } else {
        module_logger("drivers")->info("replay {}: light state {} from viewport frame {}", name_, state_,
                                       *next.at_frame);
      }
    }
    return state_;
  }

  std::mutex mutex_;
  const std::string name_;
  const std::vector<RecordedState> states_;
  const Clock::time_point start_;
  const double start_s_;
  std::int64_t viewport_frames_ = 0;
  int state_ = 0;
  std::vector<std::optional<Clock::time_point>> since_;
};

// The timelines of the recordings replayed in this process, by canonical folder, while a
// replay camera of them lives.
std::mutex timelines_mutex;
std::map<std::filesystem::path, std::weak_ptr<ReplayTimeline>>& timelines() {
  static std::map<std::filesystem::path, std::weak_ptr<ReplayTimeline>> map;
  return map;
}

std::optional<std::filesystem::path> timeline_key(const std::filesystem::path& recording) {
  std::error_code ec;
  std::filesystem::path key = std::filesystem::canonical(recording, ec);
  if (ec) return std::nullopt;
  return key;
}

std::shared_ptr<ReplayTimeline> find_timeline(const std::filesystem::path& recording) {
  const std::optional<std::filesystem::path> key = timeline_key(recording);
  if (!key) return nullptr;
  std::lock_guard lock(timelines_mutex);
  const auto it = timelines().find(*key);
  return it == timelines().end() ? nullptr : it->second.lock();
}

std::shared_ptr<ReplayTimeline> shared_timeline(const Recording& recording, double start_s) {
  const std::filesystem::path key = timeline_key(recording.dir()).value_or(recording.dir());
  std::lock_guard lock(timelines_mutex);
  std::weak_ptr<ReplayTimeline>& slot = timelines()[key];
  std::shared_ptr<ReplayTimeline> timeline = slot.lock();
  if (!timeline) {
    timeline = std::make_shared<ReplayTimeline>(recording.dir().string(), recorded_timeline(recording.manifest()), start_s);
    slot = timeline;
  }
  return timeline;
}

class ReplayBackend final : public CameraBackend {
 protected:
  std::string device_description() const override { return "replay " + options().device; }

  Status open_device() override {
    Result<Recording> rec = Recording::open(options().device);
    if (!rec.ok()) return rec.error();
    recording_ = std::make_shared<const Recording>(std::move(rec).value());
    // Kept over a close and open again: a reconnect does not restart the light's timeline.
    if (!timeline_) timeline_ = shared_timeline(*recording_, options().replay.start_s);
    const RecordingManifest& m = recording_->manifest();
    camera_ = m.find_camera(name());
    if (!camera_) {
      std::vector<std::string> names;
      for (const RecordedCamera& c : m.cameras) names.push_back(c.name);
      return device_error(ErrorCode::kNotFound,
                          fmt::format("the recording has no camera '{}' (recorded: {})", name(), join(names, ", ")));
    }
    if (camera_->role != options().role) {
      return device_error(ErrorCode::kInvalidArgument,
                          fmt::format("the recorded camera '{}' is a {} camera, the config says {}", name(),
                                      camera_role_name(camera_->role), camera_role_name(options().role)));
    }
    state_ = timeline_->current();
    if (camera_->role == CameraRole::kViewport) {
      stream_ = viewport_stream(state_);
      if (m.frames_of(name(), FrameRole::kViewport).empty()) {
        return device_error(ErrorCode::kInvalidInput, "the recording has no viewport frames");
      }
    } else {
      for (const CapturePosition& wanted : options().positions) {
        const CapturePosition* recorded = camera_->find_position(wanted.tag);
        if (!recorded || m.frames_of(name(), FrameRole::kBracket, wanted.tag).empty()) {
          return device_error(ErrorCode::kNotFound, "the recording has no bracket at " + wanted.tag);
        }
        if (recorded->position_m != wanted.position_m || recorded->rotation_deg != wanted.rotation_deg) {
          module_logger("drivers")->warn("{}: position {} differs between the config and the recording", describe(),
                                         wanted.tag);
        }
      }
      const std::string first = options().positions.empty() ? camera_->positions.front().tag
                                                             : options().positions.front().tag;
      stream_ = fisheye_stream(first, state_);
      if (stream_.empty()) return device_error(ErrorCode::kNotFound, "the recording has no bracket at " + first);
    }
    std::lock_guard lock(mutex_);
    disconnected_ = false;
    cache_.clear();
    current_ = 0;
    return {};
  }

  void close_device() override {
    std::lock_guard lock(mutex_);
    cache_.clear();
    recording_.reset();
    camera_ = nullptr;
  }

  CameraCapabilities query_capabilities() const override {
    CameraCapabilities c;
    c.exposure_metadata = true;  // every served frame carries its recorded exposure
    c.exposure_latency_frames = 0;
    c.gain_control = false;
    c.selects_position = true;
    return c;
  }

  Status validate_device(StreamConfig& config) const override {
    // A recording cannot be rescaled: a size it was not recorded at is the wrong recording.
    if (config.width > 0 && (config.width != camera_->width || config.height != camera_->height)) {
      return fail(ErrorCode::kInvalidInput,
                  fmt::format("{}: camera '{}' was recorded at {} x {}, the config asks for {} x {} (width, height)",
                              options().device, camera_->name, camera_->width, camera_->height, config.width,
                              config.height));
    }
    config.pixel_format = camera_->pixel_format;
    config.width = camera_->width;
    config.height = camera_->height;
    if (options().replay.paced) config.frame_rate_hz = camera_->frame_rate_hz;
    const RecordedFrame& first = frame(stream_.front());
    if (camera_->role == CameraRole::kViewport) {
      config.exposure_us = first.exposure_us;  // what was recorded; a replay cannot change it
    } else {
      // The recorded exposure closest to the one asked for (the shortest for 0).
      double best = first.exposure_us;
      for (std::size_t i : stream_) {
        const double e = frame(i).exposure_us;
        if (std::abs(e - config.exposure_us) < std::abs(best - config.exposure_us)) best = e;
      }
      config.exposure_us = best;
    }
    config.gain = first.gain > 0 ? first.gain : config.gain;
    return {};
  }

  Status configure_device(const StreamConfig& config) override {
    std::lock_guard lock(mutex_);
    period_ = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / config.frame_rate_hz));
    if (camera_->role == CameraRole::kFisheye) {
      for (std::size_t k = 0; k < stream_.size(); ++k) {
        if (same_exposure(frame(stream_[k]).exposure_us, config.exposure_us)) current_ = k;
      }
    }
    set_backpressure(!options().replay.paced);
    return {};
  }

  Status start_device() override {
    std::lock_guard lock(mutex_);
    if (disconnected_) return device_error(ErrorCode::kDisconnected, "disconnected; close and open it again");
    next_sequence_ = 0;
    served_ = 0;
    served_index_ = 0;
    lag_left_ = 0;
    start_ = Clock::now();
    next_due_ = start_;
    return {};
  }

  void stop_device() override {}

  Result<AppliedControl> set_exposure_device(double exposure_us) override {
    std::lock_guard lock(mutex_);
    if (camera_->role == CameraRole::kViewport) {
      return device_error(ErrorCode::kUnsupported,
                          "unsupported control: exposure (a replayed viewport shows what was recorded)");
    }
    follow_timeline();
    const std::optional<std::size_t> k = find_exposure(exposure_us);
    if (!k) {
      return device_error(ErrorCode::kUnsupported,
                          fmt::format("exposure {} us is not in the recording at {} (recorded: {})", exposure_us,
                                      position_tag(), exposure_list(stream_exposures())));
    }
    if (*k != current_) {
      lagged_ = current_;
      lag_left_ = options().faults.exposure_lag_frames;
    }
    current_ = *k;
    // The replay applies a setting from its next frame on; an injected lag is a fault
    // of the sensor and is left for Camera to notice in the frames' metadata.
    return AppliedControl{frame(stream_[current_]).exposure_us, next_sequence_};
  }

  std::optional<std::vector<double>> recorded_bracket_device(const std::string& tag) const override {
    std::lock_guard lock(mutex_);
    if (camera_->role != CameraRole::kFisheye) return std::nullopt;
    std::vector<double> exposures;
    for (std::size_t i : state_frames(FrameRole::kBracket, tag, timeline_->current())) {
      const RecordedFrame& f = frame(i);
      exposures.push_back(f.requested_exposure_us > 0 ? f.requested_exposure_us : f.exposure_us);
    }
    if (exposures.empty()) return std::nullopt;
    return exposures;
  }

  Status select_position_device(const CapturePosition& position) override {
    std::lock_guard lock(mutex_);
    if (camera_->role != CameraRole::kFisheye) {
      return device_error(ErrorCode::kUnsupported, "a viewport camera has no capture positions");
    }
    state_ = timeline_->current();
    std::vector<std::size_t> frames = fisheye_stream(position.tag, state_);
    if (frames.empty()) return device_error(ErrorCode::kNotFound, "the recording has no bracket at " + position.tag);
    switch_stream(std::move(frames));
    return {};
  }

  Result<Frame> acquire_frame_device(const std::stop_token& stop) override {
    std::unique_lock lock(mutex_);
    const FaultOptions& faults = options().faults;
    if (disconnected_) return device_error(ErrorCode::kDisconnected, "disconnected");
    std::uint64_t sequence = next_sequence_++;
    std::optional<std::size_t> index = pick();
    if (faults.drop_frame >= 0 && sequence == static_cast<std::uint64_t>(faults.drop_frame)) {
      // Lost in transport: its slot passes, the next frame comes with the next number.
      wait_until_due(lock, stop, index);
      if (stop.stop_requested()) return fail(ErrorCode::kCancelled, "stopped");
      sequence = next_sequence_++;
      index = pick();
    }
    if (!index) {
      return device_error(ErrorCode::kDisconnected,
                          fmt::format("the recording ended after {} frames (set replay.loop to loop)", served_));
    }
    if (faults.disconnect_frame >= 0 && sequence == static_cast<std::uint64_t>(faults.disconnect_frame)) {
      disconnected_ = true;
      return device_error(ErrorCode::kDisconnected, fmt::format("disconnected at frame {} (injected fault)", sequence));
    }
    wait_until_due(lock, stop, index);
    if (faults.delay_frame >= 0 && sequence == static_cast<std::uint64_t>(faults.delay_frame)) {
      const auto until = Clock::now() + std::chrono::duration<double, std::milli>(faults.delay_ms);
      wake_.wait_until(lock, stop, std::chrono::time_point_cast<Clock::duration>(until), [] { return false; });
    }
    if (stop.stop_requested()) return fail(ErrorCode::kCancelled, "stopped");

    const RecordedFrame& recorded = frame(*index);
    Result<cv::Mat> image = cached_image(*index);
    if (!image.ok()) return device_error(ErrorCode::kInvalidFrame, image.error().message);
    Frame f;
    f.pixel_format = recorded.pixel_format;
    f.width = recorded.width;
    f.height = recorded.height;
    f.image = image->clone();  // consumers may draw on their frame; the cache stays intact
    if (faults.corrupt_frame >= 0 && sequence == static_cast<std::uint64_t>(faults.corrupt_frame)) {
      f.image = f.image.rowRange(0, f.height - 1).clone();
    }
    f.requested_exposure_us = recorded.requested_exposure_us;
    f.exposure_us = recorded.exposure_us;
    f.gain = recorded.gain;
    f.sequence = sequence;
    ++served_;
    return f;
  }

 private:
  const RecordedFrame& frame(std::size_t index) const { return recording_->manifest().frames[index]; }

  std::string position_tag() const { return frame(stream_.front()).position; }

  std::vector<double> stream_exposures() const {
    std::vector<double> out;
    for (std::size_t i : stream_) out.push_back(frame(i).exposure_us);
    return out;
  }

  std::optional<std::size_t> find_exposure(double exposure_us) const {
    for (std::size_t k = 0; k < stream_.size(); ++k) {
      const RecordedFrame& f = frame(stream_[k]);
      if (same_exposure(f.requested_exposure_us, exposure_us) || same_exposure(f.exposure_us, exposure_us)) return k;
    }
    return std::nullopt;
  }

  // The recorded frame to serve next (mutex_ held): the viewport's next frame, or the
  // fisheye frame at the current exposure (the previous one while a lag lasts).
  std::optional<std::size_t> pick() {
    if (camera_->role == CameraRole::kFisheye) {
      follow_timeline();
      if (lag_left_ > 0) {
        --lag_left_;
        return stream_[lagged_];
      }
      return stream_[current_];
    }
    const int state = timeline_->next_viewport_frame();
    if (state != state_) {
      state_ = state;
      stream_ = viewport_stream(state_);
    }
    const std::size_t n = stream_.size();
    if (served_index_ >= n && !options().replay.loop) return std::nullopt;
    const std::size_t k = served_index_ % n;
    ++served_index_;
    return stream_[k];
  }

  // Paced: waits until the frame's recorded time (viewport) or the next period
  // (fisheye), measured from start(); loops continue the recorded clock.
  void wait_until_due(std::unique_lock<std::mutex>& lock, const std::stop_token& stop, std::optional<std::size_t> index) {
    if (!options().replay.paced || !index) return;
    Clock::time_point due = next_due_;
    if (camera_->role == CameraRole::kViewport) {
      const std::int64_t first = frame(stream_.front()).timestamp_ns;
      const std::int64_t span = frame(stream_.back()).timestamp_ns - first + period_.count();
      const std::uint64_t loops = (served_index_ - 1) / stream_.size();
      due = start_ + std::chrono::nanoseconds(frame(*index).timestamp_ns - first +
                                              static_cast<std::int64_t>(loops) * span);
    } else {
      next_due_ += period_;
    }
    wake_.wait_until(lock, stop, due, [] { return false; });
  }

  // The camera's frames of `role` at `tag` in light state `state`, or, when that state
  // has none, in the nearest earlier state that has.
  std::vector<std::size_t> state_frames(FrameRole role, const std::string& tag, int state) const {
    const RecordingManifest& m = recording_->manifest();
    for (; state > 0; --state) {
      std::vector<std::size_t> frames = m.frames_of(name(), role, tag, state);
      if (!frames.empty()) return frames;
    }
    return m.frames_of(name(), role, tag, 0);
  }
  std::vector<std::size_t> viewport_stream(int state) const { return state_frames(FrameRole::kViewport, "", state); }
  // A position's bracket with its metering frames, by exposure.
  std::vector<std::size_t> fisheye_stream(const std::string& tag, int state) const {
    std::vector<std::size_t> frames = state_frames(FrameRole::kBracket, tag, state);
    if (frames.empty()) return frames;
    const std::vector<std::size_t> metering = recording_->manifest().frames_of(name(), FrameRole::kMetering, tag,
                                                                               state_of(frames.front()));
    frames.insert(frames.end(), metering.begin(), metering.end());
    std::sort(frames.begin(), frames.end(),
              [this](std::size_t a, std::size_t b) { return frame(a).exposure_us < frame(b).exposure_us; });
    return frames;
  }
  int state_of(std::size_t index) const {
    for (const RecordedState& s : recording_->manifest().timeline) {
      if (index >= s.first_frame && index < s.end_frame) return s.index;
    }
    return 0;
  }
  // Fisheye, mutex_ held: into the current light state's frames at the same position
  // and exposure.
  void follow_timeline() {
    const int state = timeline_->current();
    if (state == state_) return;
    state_ = state;
    std::vector<std::size_t> frames = fisheye_stream(position_tag(), state_);
    if (!frames.empty()) switch_stream(std::move(frames));
  }
  // Fisheye, mutex_ held: serves `frames` from now on, at the exposure served so far.
  void switch_stream(std::vector<std::size_t> frames) {
    const double exposure = frame(stream_[current_]).exposure_us;
    stream_ = std::move(frames);
    current_ = 0;
    for (std::size_t k = 0; k < stream_.size(); ++k) {
      if (same_exposure(frame(stream_[k]).exposure_us, exposure)) current_ = k;
    }
    lag_left_ = 0;
  }

  Result<cv::Mat> cached_image(std::size_t index) {
    auto it = cache_.find(index);
    if (it != cache_.end()) return it->second;
    Result<cv::Mat> image = recording_->load_image(frame(index));
    if (!image.ok()) return image;
    if (cache_.size() >= kImageCacheFrames) cache_.erase(cache_.begin());
    cache_.emplace(index, *image);
    return image;
  }

  std::shared_ptr<const Recording> recording_;
  const RecordedCamera* camera_ = nullptr;
  std::shared_ptr<ReplayTimeline> timeline_;

  mutable std::mutex mutex_;  // guards everything below: hooks run on two threads
  std::condition_variable_any wake_;  // only woken by stop requests
  std::vector<std::size_t> stream_;   // manifest indices served: viewport frames, or one position's bracket
  int state_ = 0;                     // the light state stream_ is of
  std::size_t current_ = 0;           // fisheye: index into stream_ of the current exposure
  std::size_t lagged_ = 0;            // fisheye: the exposure still served while a lag lasts
  int lag_left_ = 0;
  std::size_t served_index_ = 0;      // viewport: frames of stream_ taken so far (with loops)
  std::uint64_t next_sequence_ = 0;
  std::uint64_t served_ = 0;
  bool disconnected_ = false;
  std::chrono::nanoseconds period_{33'333'333};
  Clock::time_point start_;
  Clock::time_point next_due_;
  std::map<std::size_t, cv::Mat> cache_;
};

}  // namespace

std::optional<Clock::time_point> replay_state_since(const std::filesystem::path& recording, int state) {
  const std::shared_ptr<ReplayTimeline> timeline = find_timeline(recording);
  if (!timeline) return std::nullopt;
  return timeline->since(state);
}

std::optional<int> replay_state(const std::filesystem::path& recording) {
  const std::shared_ptr<ReplayTimeline> timeline = find_timeline(recording);
  if (!timeline) return std::nullopt;
  return timeline->current();
}

Result<std::unique_ptr<Camera>> make_replay_camera(const CameraOptions& options) {
  if (options.device.empty()) {
    return fail(ErrorCode::kInvalidArgument,
                "camera '" + options.name + "': the replay driver needs device = the recording folder");
  }
  return std::make_unique<Camera>(options, std::make_unique<ReplayBackend>());
}

}  // namespace omnilux
