// Small recordings written by RecordingWriter for the driver tests: a viewport camera
// with viewport frames, optionally calibration views, and a calibration frame, and a
// fisheye camera with a bracket at C1 and C2, in temporary folders removed afterwards.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "drivers/recording_writer.h"

namespace omnilux::testing {

// A unique folder under the system's temporary directory, removed on destruction.
class TempDir {
 public:
  explicit TempDir(const std::string& name) {
    static int counter = 0;
    path_ = std::filesystem::temp_directory_path() /
            ("omnilux-" + name + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
    std::filesystem::remove_all(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

struct RecordingSpec {
  int width = 16;
  int height = 12;
  PixelFormat viewport_format = PixelFormat::kRgb8;
  PixelFormat fisheye_format = PixelFormat::kMono16;
  int viewport_frames = 3;
  int calibration_views = 0;  // before the calibration frame, sequences 50, 51, ...
  double viewport_rate_hz = 30;
  std::vector<double> exposures_us = {250, 1000, 4000};
  // Later states of the light (a timeline): each repeats the viewport frames and the
  // brackets, at at_frame = state × state_every_frames, or at_s = state × 10 s.
  int later_states = 0;
  bool timed_by_frame = true;
  int state_every_frames = 2;
  // The later states' brackets (empty: exposures_us), with metering frames at the
  // exposures_us they lack.
  std::vector<double> later_exposures_us;
};

// An image whose pixels encode the frame: the test can tell every frame apart and
// checks round trips bit for bit.
inline cv::Mat pattern_image(PixelFormat format, int width, int height, int seed) {
  cv::Mat image(height, width, pixel_format_cv_type(format));
  cv::RNG rng(static_cast<std::uint64_t>(seed) + 1);
  rng.fill(image, cv::RNG::UNIFORM, 0, pixel_format_bit_depth(format) == 16 ? 65536 : 256);
  return image;
}

inline Frame make_frame(const std::string& camera, PixelFormat format, int width, int height, std::uint64_t sequence,
                        std::int64_t timestamp_ns, double exposure_us, int seed) {
  Frame f;
  f.camera = camera;
  f.pixel_format = format;
  f.width = width;
  f.height = height;
  f.image = pattern_image(format, width, height, seed);
  f.sequence = sequence;
  f.timestamp_ns = timestamp_ns;
  f.requested_exposure_us = exposure_us;
  f.exposure_us = exposure_us;
  f.gain = 1.0;
  return f;
}

inline const std::vector<CapturePosition>& rig_positions() {
  static const std::vector<CapturePosition> p = {{"C1", {-0.25, 0.3, 0.05}, {0, 0, 0}},
                                                 {"C2", {0.25, 0.3, 0.05}, {0, 0, 10}}};
  return p;
}

// Writes the recording; ADD_FAILURE on any error.
inline void write_recording(const std::filesystem::path& dir, const RecordingSpec& spec = {}) {
  Result<RecordingWriter> w = RecordingWriter::create(dir, "omnilux tests");
  if (!w.ok()) {
    ADD_FAILURE() << w.error().message;
    return;
  }
  auto check = [](const auto& r) {
    if (!r.ok()) ADD_FAILURE() << r.error().message;
  };
  w->set_source({{"generator", "recording_fixture"}});
  check(w->add_camera({"viewport", CameraRole::kViewport, spec.viewport_format, spec.width, spec.height,
                       spec.viewport_rate_hz, {}}));
  check(w->add_camera({"fisheye", CameraRole::kFisheye, spec.fisheye_format, spec.width, spec.height, 30,
                       rig_positions()}));
  if (spec.later_states > 0) check(w->begin_state(std::nullopt, std::nullopt, "name = \"first\"\n"));
  int seed = 0;
  const auto period_ns = static_cast<std::int64_t>(1e9 / spec.viewport_rate_hz);
  for (int i = 0; i < spec.viewport_frames; ++i) {
    check(w->add_frame(make_frame("viewport", spec.viewport_format, spec.width, spec.height, i, i * period_ns, 0,
                                  seed++),
                       FrameRole::kViewport));
  }
  for (int i = 0; i < spec.calibration_views; ++i) {
    check(w->add_frame(make_frame("viewport", spec.viewport_format, spec.width, spec.height, 50 + i, 0, 0, seed++),
                       FrameRole::kCalibrationView));
  }
  check(w->add_frame(make_frame("viewport", spec.viewport_format, spec.width, spec.height, 100, 0, 0, seed++),
                     FrameRole::kCalibration));
  const auto add_brackets = [&](const std::vector<double>& bracket, const std::vector<double>& metering) {
    for (const CapturePosition& p : rig_positions()) {
      std::uint64_t fisheye_sequence = 0;
      for (double e : metering) {
        check(w->add_frame(make_frame("fisheye", spec.fisheye_format, spec.width, spec.height, fisheye_sequence,
                                      static_cast<std::int64_t>(fisheye_sequence) * 40'000'000, e, seed++),
                           FrameRole::kMetering, p.tag));
        fisheye_sequence += 3;
      }
      for (double e : bracket) {
        check(w->add_frame(make_frame("fisheye", spec.fisheye_format, spec.width, spec.height, fisheye_sequence,
                                      static_cast<std::int64_t>(fisheye_sequence) * 40'000'000, e, seed++),
                           FrameRole::kBracket, p.tag));
        fisheye_sequence += 3;
      }
    }
  };
  add_brackets(spec.exposures_us, {});
  for (int state = 1; state <= spec.later_states; ++state) {
    if (spec.timed_by_frame) {
      check(w->begin_state(std::nullopt, state * spec.state_every_frames, "name = \"later\"\n"));
    } else {
      check(w->begin_state(10.0 * state, std::nullopt, "name = \"later\"\n"));
    }
    for (int i = 0; i < spec.viewport_frames; ++i) {
      check(w->add_frame(make_frame("viewport", spec.viewport_format, spec.width, spec.height, 1000 * state + i,
                                    i * period_ns, 0, seed++),
                         FrameRole::kViewport));
    }
    if (spec.later_exposures_us.empty()) {
      add_brackets(spec.exposures_us, {});
    } else {
      std::vector<double> metering;
      for (double e : spec.exposures_us) {
        if (std::find(spec.later_exposures_us.begin(), spec.later_exposures_us.end(), e) ==
            spec.later_exposures_us.end()) {
          metering.push_back(e);
        }
      }
      add_brackets(spec.later_exposures_us, metering);
    }
  }
  check(w->add_truth_json("scene.json", {{"lamps", 2}}, "the scene"));
  check(w->finish());
}

}  // namespace omnilux::testing
