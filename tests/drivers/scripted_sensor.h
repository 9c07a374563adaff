// A tiny in-test backend whose sensor is fully scripted: it emits frames on demand or
// free-running, applies exposures a configurable number of frames late, may report
// stale metadata, and records the exposure each frame was really taken with, so tests
// can check the bookkeeping of Camera against the truth.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include "drivers/camera.h"

namespace omnilux::testing {

struct SensorScript {
  bool metadata = false;          // frames carry the exposure they were taken with
  int latency_frames = 0;         // frames after a set that still use the old exposure
  int stale_metadata_frames = 0;  // further frames that use the new exposure but report the old one
  double exposure_step_us = 10;   // the sensor rounds exposures to this step
  std::uint64_t first_sequence = 1000;
  bool free_running = true;       // otherwise frames come only when allow()ed
  std::optional<std::uint64_t> invalid_at;     // frame index delivered with the wrong size
  std::optional<std::uint64_t> disconnect_at;  // frame index at which the device vanishes
  std::optional<std::uint64_t> skip_at;        // frame index the transport loses
  bool gain_control = false;
  bool exact_sequence = false;  // set_exposure_device() says which frame first carries it
};

class ScriptedSensor final : public CameraBackend {
 public:
  explicit ScriptedSensor(SensorScript script) : script_(script) {}

  // Lets `n` more frames out when not free-running.
  void allow(int n) {
    {
      std::lock_guard lock(mutex_);
      budget_ += n;
    }
    cv_.notify_all();
  }
  // The exposure the sensor really used for the frame with this sequence number.
  double true_exposure(std::uint64_t sequence) const {
    std::lock_guard lock(mutex_);
    auto it = truth_.find(sequence);
    return it == truth_.end() ? -1 : it->second;
  }
  std::uint64_t produced() const {
    std::lock_guard lock(mutex_);
    return produced_;
  }
  using CameraBackend::set_backpressure;

 protected:
  Status open_device() override { return {}; }

  Status validate_device(StreamConfig& config) const override {
    if (config.pixel_format == PixelFormat::kYuyv) return fail(ErrorCode::kUnsupported, "no YUYV on this sensor");
    if (config.width == 0) {
      config.width = 64;
      config.height = 48;
    }
    if (config.exposure_us > 0) config.exposure_us = round_exposure(config.exposure_us);
    return {};
  }

  Status configure_device(const StreamConfig& config) override {
    std::lock_guard lock(mutex_);
    config_ = config;
    used_ = reported_ = config.exposure_us;
    return {};
  }

  Status start_device() override {
    std::lock_guard lock(mutex_);
    produced_ = 0;
    return {};
  }
  void stop_device() override {}

  Result<Frame> acquire_frame_device(const std::stop_token& stop) override {
    std::unique_lock lock(mutex_);
    if (script_.free_running) {
      lock.unlock();
      std::this_thread::sleep_for(std::chrono::microseconds(200));
      lock.lock();
    } else {
      cv_.wait_for(lock, stop, std::chrono::milliseconds(50), [&] { return budget_ > 0; });
      if (stop.stop_requested()) return fail(ErrorCode::kCancelled, "stopped");
      if (budget_ == 0) return fail(ErrorCode::kTimeout, "no frame yet");
      --budget_;
    }
    const std::uint64_t index = produced_++;
    if (script_.disconnect_at && index >= *script_.disconnect_at) {
      return fail(ErrorCode::kDisconnected, "device unplugged");
    }
    // A control written counts down frame by frame, as a sensor's pipeline does.
    for (auto& p : pending_) --p.frames_left;
    while (!pending_.empty() && pending_.front().frames_left < 0) {
      used_ = pending_.front().exposure_us;
      stale_left_ = script_.stale_metadata_frames;
      pending_.erase(pending_.begin());
    }
    if (stale_left_ > 0) --stale_left_;
    else reported_ = used_;
    if (script_.skip_at && index == *script_.skip_at) ++skipped_;
    const std::uint64_t sequence = script_.first_sequence + index + skipped_;
    truth_[sequence] = used_;

    Frame f;
    f.pixel_format = config_.pixel_format;
    f.width = config_.width;
    f.height = config_.height;
    const int rows = script_.invalid_at && index == *script_.invalid_at ? config_.height - 1 : config_.height;
    f.image = cv::Mat(rows, config_.width, pixel_format_cv_type(config_.pixel_format),
                      cv::Scalar::all(static_cast<double>(sequence % 256)));
    f.sequence = sequence;
    if (script_.metadata) f.exposure_us = reported_;
    return f;
  }

  Result<AppliedControl> set_exposure_device(double exposure_us) override {
    std::lock_guard lock(mutex_);
    AppliedControl applied{round_exposure(exposure_us), std::nullopt};
    pending_.push_back({applied.value, script_.latency_frames});
    if (script_.exact_sequence) {
      applied.first_sequence = script_.first_sequence + produced_ + skipped_ + script_.latency_frames;
    }
    return applied;
  }

  Result<AppliedControl> set_gain_device(double gain) override { return AppliedControl{gain, std::nullopt}; }

  std::string device_description() const override { return "scripted test sensor"; }

  CameraCapabilities query_capabilities() const override {
    CameraCapabilities c;
    c.exposure_metadata = script_.metadata;
    c.exposure_latency_frames = script_.latency_frames;
    c.gain_control = script_.gain_control;
    return c;
  }

 private:
  double round_exposure(double us) const {
    return std::max(script_.exposure_step_us, std::round(us / script_.exposure_step_us) * script_.exposure_step_us);
  }

  struct Pending {
    double exposure_us;
    int frames_left;
  };

  const SensorScript script_;
  mutable std::mutex mutex_;
  std::condition_variable_any cv_;
  StreamConfig config_;
  int budget_ = 0;
  std::uint64_t produced_ = 0;
  std::uint64_t skipped_ = 0;
  double used_ = 0;      // exposure the sensor uses now
  double reported_ = 0;  // exposure its metadata reports now
  int stale_left_ = 0;
  std::vector<Pending> pending_;
  std::map<std::uint64_t, double> truth_;
};

// A Camera over a ScriptedSensor, with the sensor at hand to script and check it.
struct ScriptedCamera {
  std::unique_ptr<Camera> camera;
  ScriptedSensor* sensor;  // owned by camera
};

inline ScriptedCamera scripted_camera(CameraOptions options, SensorScript script = {}) {
  auto sensor = std::make_unique<ScriptedSensor>(script);
  ScriptedSensor* raw = sensor.get();
  return {std::make_unique<Camera>(std::move(options), std::move(sensor)), raw};
}

}  // namespace omnilux::testing
