// Fakes for the daemon runtime's tests: a MapPipeline whose states paint a marker into
// the live frame, and a small replay recording (a viewport and a fisheye with brackets
// at C1 and C2) written with the real RecordingWriter, served by the real replay backend.
#pragma once

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "app/map_pipeline.h"
#include "config/rig_config.h"
#include "drivers/recording_writer.h"

namespace omnilux::testing {

// The marker a fake state paints: its value in the top-left corner square.
inline constexpr int kMarkerSize = 8;

// The marker of an interim (relit) state is its full state's value plus this.
inline constexpr int kRelitMarkerOffset = 100;
// The estimated error a fake relight reports.
inline constexpr double kFakeRelightError = 0.03;

class FakeState final : public MapState {
 public:
  explicit FakeState(int value, bool relit = false) : value_(value), relit_(relit) {}
  int value() const { return value_; }

  Status composite(const cv::Mat& frame, cv::Mat& out) const override {
    out = frame.clone();
    out(cv::Rect(0, 0, kMarkerSize, kMarkerSize)).setTo(cv::Scalar::all(value_));
    return {};
  }
  Status save(const std::filesystem::path& dir) const override {
    std::ofstream(dir / "fake_state.json") << nlohmann::json{{"value", value_}}.dump();
    return {};
  }
  nlohmann::json summary() const override {
    nlohmann::json out = {{"value", value_}};
    if (relit_) out["layers"] = {{"relit", true}, {"estimated_rel_error", kFakeRelightError}, {"relight_ms", 1.0}};
    return out;
  }

 private:
  int value_;
  bool relit_;
};

// The failure of a build with fail_input: a file and its field.
inline constexpr const char* kFakeBadInput = "recording/frames/0007.png: image: not a readable image";

// Until `released` (or a stop request): a build's stage a test holds. false when stopped.
inline bool hold_while(const std::atomic<bool>& held, const std::stop_token& stop) {
  while (held) {
    if (stop.stop_requested()) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return !stop.stop_requested();
}

// What a test steers and observes of its FakePipeline (shared, as the daemon owns the pipeline).
struct FakeControl {
  std::atomic<int> builds{0};          // build() calls
  std::atomic<int> rerenders{0};
  std::atomic<int> next_value{101};    // the value of the next built state
  std::atomic<bool> fail{false};       // build() fails
  std::atomic<bool> fail_input{false};  // build() fails on a recording's file it cannot use
  std::atomic<bool> throw_{false};     // build() throws
  std::atomic<int> build_ms{0};        // how long build() takes (stops early on a stop request)
  std::atomic<int> captures_seen{0};   // captures of the last build
  std::atomic<int> bracket_frames_seen{0};
  std::atomic<bool> ask_extra{false};       // build() asks for every further position
  std::atomic<int> extra_positions_seen{0};  // further positions the last build was offered
  std::atomic<int> extra_frames_taken{0};    // bracket frames it took at them
  // With a state in use, build() relights it first: publishes an interim state (marker
  // the full value + kRelitMarkerOffset) unless the relight is refused.
  std::atomic<bool> relight{false};
  std::atomic<bool> relight_refused{false};
  std::atomic<bool> hold_relight{false};  // build() waits inside the relight until cleared
  std::atomic<bool> hold_full{false};     // build() waits after the interim until cleared
  std::atomic<int> relights_published{0};
  // With hold_phase >= 0, build() reports the phases of kFakePhases in turn and waits in
  // kFakePhases[hold_phase] until release_phase is set or a stop is requested.
  std::atomic<int> hold_phase{-1};
  std::atomic<bool> release_phase{false};
};

// The phases of a rebuild after the capture, as the real pipeline reports them.
inline const std::vector<std::string> kFakePhases = {"calibration", "merge", "map", "relight", "render"};

class FakePipeline final : public MapPipeline {
 public:
  explicit FakePipeline(std::shared_ptr<FakeControl> control) : c_(std::move(control)) {}

  Result<std::shared_ptr<const MapState>> build(const BuildInput& input, const MapState* previous,
                                                const ProgressFn& progress, const std::stop_token& stop) override {
    ++c_->builds;
    c_->captures_seen = static_cast<int>(input.captures.size());
    int frames = 0;
    for (const FisheyeBracket& capture : input.captures) frames += static_cast<int>(capture.bracket.size());
    c_->bracket_frames_seen = frames;
    c_->extra_positions_seen = static_cast<int>(input.extra_positions.size());
    c_->extra_frames_taken = 0;
    if (c_->ask_extra && input.capture_extra) {
      for (const std::string& tag : input.extra_positions) {
        Result<FisheyeBracket> extra = input.capture_extra(tag);
        if (!extra) return extra.error();
        c_->extra_frames_taken += static_cast<int>(extra->bracket.size());
      }
    }
    if (c_->hold_phase >= 0) {
      for (std::size_t i = 0; i < kFakePhases.size(); ++i) {
        progress(kFakePhases[i], 0.3 + 0.1 * static_cast<double>(i));
        if (static_cast<int>(i) != c_->hold_phase) continue;
        while (!c_->release_phase) {
          if (stop.stop_requested()) return fail(ErrorCode::kCancelled, "stopped");
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
      }
    }
    progress("fake build", 0.5);
    if (c_->relight && previous != nullptr && input.publish_interim) {
      progress("relight", 0.6);
      if (!hold_while(c_->hold_relight, stop)) return fail(ErrorCode::kCancelled, "stopped");
      if (!c_->relight_refused) {
        input.publish_interim(std::make_shared<FakeState>(c_->next_value + kRelitMarkerOffset, true));
        ++c_->relights_published;
      }
      if (!hold_while(c_->hold_full, stop)) return fail(ErrorCode::kCancelled, "stopped");
    }
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(c_->build_ms.load());
    while (std::chrono::steady_clock::now() < until) {
      if (stop.stop_requested()) return fail(ErrorCode::kCancelled, "stopped");
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    if (c_->throw_) throw std::runtime_error("fake pipeline exploded");
    if (c_->fail) return fail(ErrorCode::kRuntime, "fake build failed on purpose");
    if (c_->fail_input) return fail(ErrorCode::kInvalidInput, std::string(kFakeBadInput));
    return std::shared_ptr<const MapState>(std::make_shared<FakeState>(c_->next_value++));
  }

  Result<std::shared_ptr<const MapState>> rerender(const MapState& previous, const ProgressFn&,
                                                   const std::stop_token&) override {
    ++c_->rerenders;
    const auto* fake = dynamic_cast<const FakeState*>(&previous);
    if (!fake) return fail(ErrorCode::kUnsupported, "not a fake state");
    return std::shared_ptr<const MapState>(std::make_shared<FakeState>(fake->value() + 1));
  }

  Result<std::shared_ptr<const MapState>> load(const std::filesystem::path& dir) override {
    std::ifstream in(dir / "fake_state.json");
    if (!in) return fail(ErrorCode::kInvalidInput, (dir / "fake_state.json").string() + ": missing");
    const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
    if (!j.is_object() || !j.contains("value")) {
      return fail(ErrorCode::kInvalidInput, (dir / "fake_state.json").string() + ": no value");
    }
    return std::shared_ptr<const MapState>(std::make_shared<FakeState>(j["value"].get<int>()));
  }

 private:
  std::shared_ptr<FakeControl> c_;
};

// An object of this name makes the factory refuse the config.
inline constexpr const char* kUnbuildableObject = "unbuildable";

inline PipelineFactory fake_factory(std::shared_ptr<FakeControl> control) {
  return [control](const RigConfig& config, const std::filesystem::path&) -> Result<std::unique_ptr<MapPipeline>> {
    for (const ObjectOptions& o : config.objects) {
      if (o.name == kUnbuildableObject) return fail(ErrorCode::kInvalidInput, "objects[].name: cannot build this");
    }
    return std::unique_ptr<MapPipeline>(new FakePipeline(control));
  };
}

inline constexpr int kViewportWidth = 64;
inline constexpr int kViewportHeight = 48;
inline constexpr int kViewportFrames = 30;
inline constexpr int kFisheyeSize = 32;
inline const std::vector<double> kBracketUs = {1000.0, 4000.0};

inline CapturePosition position(const std::string& tag, double x) {
  CapturePosition p;
  p.tag = tag;
  p.position_m = {x, 0.3, 0.05};
  return p;
}

// A recording with `kViewportFrames` viewport frames at 30 Hz (grey 100 with the frame
// number in pixel (47, 63)) and a fisheye bracket at C1 and C2 (and C3 with `third`).
inline void write_test_recording(const std::filesystem::path& dir, bool third = false) {
  auto writer = RecordingWriter::create(dir, "omnilux runtime tests");
  ASSERT_TRUE(writer.ok()) << writer.error().message;
  RecordedCamera viewport;
  viewport.name = "viewport";
  viewport.role = CameraRole::kViewport;
  viewport.width = kViewportWidth;
  viewport.height = kViewportHeight;
  ASSERT_TRUE(writer->add_camera(viewport));
  RecordedCamera fisheye;
  fisheye.name = "fisheye";
  fisheye.role = CameraRole::kFisheye;
  fisheye.width = kFisheyeSize;
  fisheye.height = kFisheyeSize;
  fisheye.positions = {position("C1", -0.25), position("C2", 0.25)};
  if (third) fisheye.positions.push_back(position("C3", 0.0));
  ASSERT_TRUE(writer->add_camera(fisheye));

  std::uint64_t sequence = 0;
  for (int i = 0; i < kViewportFrames; ++i) {
    Frame f;
    f.image = cv::Mat(kViewportHeight, kViewportWidth, CV_8UC3, cv::Scalar::all(100));
    f.image.at<cv::Vec3b>(kViewportHeight - 1, kViewportWidth - 1) = cv::Vec3b(i, i, i);
    f.pixel_format = PixelFormat::kRgb8;
    f.width = kViewportWidth;
    f.height = kViewportHeight;
    f.timestamp_ns = static_cast<std::int64_t>(i) * 33'333'333;
    f.sequence = sequence++;
    f.camera = "viewport";
    auto added = writer->add_frame(f, FrameRole::kViewport);
    ASSERT_TRUE(added.ok()) << added.error().message;
  }
  for (const CapturePosition& p : fisheye.positions) {
    const std::string& tag = p.tag;
    for (double e : kBracketUs) {
      Frame f;
      f.image = cv::Mat(kFisheyeSize, kFisheyeSize, CV_8UC3, cv::Scalar::all(std::min(250.0, e / 20)));
      f.pixel_format = PixelFormat::kRgb8;
      f.width = kFisheyeSize;
      f.height = kFisheyeSize;
      f.requested_exposure_us = e;
      f.exposure_us = e;
      f.gain = 1;
      f.timestamp_ns = static_cast<std::int64_t>(sequence) * 33'333'333;
      f.sequence = sequence++;
      f.camera = "fisheye";
      auto added = writer->add_frame(f, FrameRole::kBracket, tag);
      ASSERT_TRUE(added.ok()) << added.error().message;
    }
  }
  ASSERT_TRUE(writer->finish());
}

// A rig on that recording: a looping, paced viewport; the fisheye at C1 and C2; a files
// output every 5th composite; the control API with images on loopback.
inline RigConfig test_rig(const std::filesystem::path& recording, const std::filesystem::path& work) {
  RigConfig rig;
  rig.daemon.state_dir = (work / "state").string();
  rig.daemon.http_listen = "127.0.0.1:8480";  // tests override the port with 0
  CameraOptions viewport;
  viewport.name = "viewport";
  viewport.role = CameraRole::kViewport;
  viewport.driver = DriverKind::kReplay;
  viewport.device = recording.string();
  viewport.width = kViewportWidth;
  viewport.height = kViewportHeight;
  viewport.replay.loop = true;
  rig.cameras.push_back(viewport);
  CameraOptions fisheye;
  fisheye.name = "fisheye";
  fisheye.role = CameraRole::kFisheye;
  fisheye.driver = DriverKind::kReplay;
  fisheye.device = recording.string();
  fisheye.width = kFisheyeSize;
  fisheye.height = kFisheyeSize;
  fisheye.exposures_us = kBracketUs;
  fisheye.positions = {position("C1", -0.25), position("C2", 0.25)};
  rig.cameras.push_back(fisheye);
  OutputOptions files;
  files.kind = OutputKind::kFiles;
  files.dir = (work / "out").string();
  files.every_n = 5;
  rig.outputs.push_back(files);
  OutputOptions http;
  http.kind = OutputKind::kHttp;
  http.stream_fps = 30;
  rig.outputs.push_back(http);
  return rig;
}

// Polls `done` every 10 ms for up to `timeout`.
template <class Pred>
bool eventually(Pred done, std::chrono::milliseconds timeout = std::chrono::milliseconds(10000)) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < until) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return done();
}

}  // namespace omnilux::testing
