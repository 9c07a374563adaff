// omnilux record: records a recording (drivers/recording.h) from the configured cameras:
// viewport frames and a calibration frame from the viewport camera, one bracket per
// capture position from each fisheye camera, all through the drivers' Camera interface
// and RecordingWriter, so whatever any backend delivers reads back through replay.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "config/loader.h"
#include "core/error.h"
#include "core/log.h"
#include "daemon/command.h"
#include "daemon/progress_bar.h"
#include "daemon/runtime/bracket_capture.h"
#include "daemon/runtime/rig_inputs.h"
#include "drivers/camera_registry.h"
#include "drivers/recording_writer.h"
#include "omnilux/build_config.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count();
}

// A planned bracket's frames, for the progress bar before it is planned: the lab's.
constexpr std::size_t kPlannedBracketGuess = 5;
// Invalid frames a viewport stream may deliver in a row before recording gives up: a
// corrupt transfer now and then is skipped (and counted), a broken stream is not.
constexpr int kMaxInvalidViewportFrames = 5;

struct RecordSettings {
  int viewport_frames = 30;
  std::chrono::milliseconds frame_timeout{3000};
  bool prompt = false;  // wait for Enter where the operator has to act (board, moving the fisheye)
};

struct OpenCamera {
  CameraOptions options;
  std::unique_ptr<Camera> camera;
};

// Camera devices that are files (replay recordings, sim scenes) are relative to the
// config file, as every path in it.
CameraOptions resolved(const CameraOptions& options, const fs::path& config_file) {
  CameraOptions o = options;
  if ((o.driver == DriverKind::kReplay || o.driver == DriverKind::kSim) && !o.device.empty()) {
    o.device = resolve_config_path(config_file, o.device).string();
  }
  return o;
}

class Recorder {
 public:
  // `config` has its paths resolved: it says how a bracket that is not configured is planned.
  Recorder(RecordSettings settings, const RigConfig& config, RecordingWriter& writer)
      : settings_(settings), config_(config), writer_(writer) {}

  Status run(std::vector<OpenCamera>& cameras) {
    int total = 0;
    for (const OpenCamera& c : cameras) {
      if (c.options.role == CameraRole::kViewport) {
        total += settings_.viewport_frames + 1;
      } else {
        // A planned bracket's length is known once it is planned: count the default's.
        const std::size_t frames = c.options.exposures_us.empty() ? kPlannedBracketGuess : c.options.exposures_us.size();
        total += static_cast<int>(c.options.positions.size() * frames);
      }
    }
    progress_ = std::make_unique<ProgressBar>(stdout, ::isatty(STDOUT_FILENO) == 1, total);
    for (OpenCamera& c : cameras) {
      Status s = c.options.role == CameraRole::kViewport ? record_viewport(*c.camera) : record_fisheye(*c.camera);
      if (!s) return s;
    }
    progress_->finish();
    return {};
  }

  int frames_written() const { return written_; }
  int frames_skipped() const { return skipped_; }

 private:
  // Waits for Enter (prompts only on a terminal); false when stdin ended.
  bool wait_for_operator(const std::string& what) {
    if (!settings_.prompt) return true;
    progress_->finish();
    std::printf("%s, then press Enter ", what.c_str());
    std::fflush(stdout);
    std::string line;
    return static_cast<bool>(std::getline(std::cin, line));
  }

  Status add(const Frame& frame, FrameRole role, const std::string& position, const std::string& label) {
    Result<std::string> file = writer_.add_frame(frame, role, position);
    if (!file.ok()) return file.error();
    ++written_;
    progress_->advance(label);
    return {};
  }

  // The next usable frame of a streaming camera; a few invalid ones are skipped.
  Result<Frame> next_usable(Camera& camera) {
    for (int invalid = 0;; ++invalid) {
      Result<Frame> frame = camera.next_frame(settings_.frame_timeout);
      if (frame.ok() || frame.error().code != ErrorCode::kInvalidFrame || invalid >= kMaxInvalidViewportFrames) {
        return frame;
      }
      ++skipped_;
      module_logger("daemon")->warn("{} (skipped)", frame.error().message);
    }
  }

  Status record_viewport(Camera& camera) {
    if (Status s = camera.start(); !s) return s;
    for (int i = 0; i < settings_.viewport_frames; ++i) {
      Result<Frame> frame = next_usable(camera);
      if (!frame.ok()) return frame.error();
      if (Status s = add(*frame, FrameRole::kViewport, "",
                         fmt::format("{} viewport frame {}/{}", camera.name(), i + 1, settings_.viewport_frames));
          !s) {
        return s;
      }
    }
    if (!wait_for_operator(fmt::format("Lay the calibration board on the table in view of '{}'", camera.name()))) {
      return fail(ErrorCode::kCancelled, "stopped at the prompt (end of input)");
    }
    // Frames queued before the board was laid down show the table without it.
    if (settings_.prompt) {
      camera.stop();
      if (Status s = camera.start(); !s) return s;
    }
    // Exposed for the board (its white must not clip for the photometric link); the
    // frame carries its exposure, which the link relates to the live frames'.
    BracketOptions wait;
    wait.frame_timeout = settings_.frame_timeout;
    Result<AutoExposedFrame> calibration = take_auto_exposed_frame(camera, wait);
    if (!calibration.ok()) return calibration.error();
    module_logger("daemon")->info("camera '{}': calibration frame auto-exposed at {:g} us in {} frames{}",
                                  camera.name(), calibration->frame.exposure_us, calibration->tried_us.size(),
                                  calibration->converged ? "" : " (not converged)");
    if (Status s = add(calibration->frame, FrameRole::kCalibration, "", camera.name() + " calibration frame"); !s) {
      return s;
    }
    camera.stop();
    return {};
  }

  Status record_fisheye(Camera& camera) {
    const CameraOptions& o = camera.options();
    BracketOptions bracket;
    bracket.frame_timeout = settings_.frame_timeout;
    for (const CapturePosition& position : o.positions) {
      if (Status s = camera.select_position(position.tag); !s) return s;
      if (!camera.capabilities().selects_position &&
          !wait_for_operator(fmt::format("Put the fisheye camera '{}' at {} ({:g}, {:g}, {:g}) m", camera.name(),
                                         position.tag, position.position_m[0], position.position_m[1],
                                         position.position_m[2]))) {
        return fail(ErrorCode::kCancelled, "stopped at the prompt (end of input)");
      }
      // A bracket is all or nothing: a failed one leaves no frame in the recording.
      Result<BracketPlanning> planning = bracket_planning(o);
      if (!planning.ok()) return planning.error();
      Result<TakenBracket> taken = take_bracket(camera, position.tag, *planning, bracket);
      if (!taken.ok()) return taken.error();
      module_logger("daemon")->info("camera '{}': {}", camera.name(), describe_bracket(*taken, position.tag));
      for (const Frame& f : taken->frames) {
        if (Status s = add(f, FrameRole::kBracket, position.tag,
                           fmt::format("{} {} {:g} us", camera.name(), position.tag, f.exposure_us));
            !s) {
          return s;
        }
      }
    }
    return {};
  }

  // [hdr] and the lens's field within map.theta_max_deg, for a planned bracket.
  Result<BracketPlanning> bracket_planning(const CameraOptions& fisheye) const {
    BracketPlanning planning;
    planning.hdr = config_.hdr;
    planning.first_exposure_us = fisheye.exposure_us;
    if (!fisheye.exposures_us.empty()) return planning;
    Result<RecordedIntrinsics> lens = fisheye_lens(fisheye);
    if (!lens.ok()) return lens.error();
    try {
      planning.roi = FisheyeCamera(lens->intrinsics).field_mask(config_.map.theta_max_deg * std::numbers::pi / 180.0);
    } catch (const Error& e) {
      return fail(e.code(), lens->source + ": " + e.what());
    }
    return planning;
  }

  RecordSettings settings_;
  const RigConfig& config_;
  RecordingWriter& writer_;
  std::unique_ptr<ProgressBar> progress_;
  int written_ = 0;
  int skipped_ = 0;
};

RecordedCamera recorded_camera(const Camera& camera) {
  const StreamConfig& c = camera.configuration();
  RecordedCamera r;
  r.name = camera.name();
  r.role = camera.options().role;
  r.pixel_format = c.pixel_format;
  r.width = c.width;
  r.height = c.height;
  r.frame_rate_hz = c.frame_rate_hz;
  if (r.role == CameraRole::kFisheye) r.positions = camera.options().positions;
  return r;
}

class RecordCommand : public Command {
 public:
  void configure(CLI::App& app) override {
    app.add_option("--config", config_file_, "Rig config file (TOML)")->required();
    app.add_option("--out", out_dir_, "Recording folder to create (must not exist, or be empty)")->required();
    app.add_option("--viewport-frames", settings_.viewport_frames, "Viewport frames to record before the calibration frame")
        ->check(CLI::Range(0, 100000))
        ->capture_default_str();
    app.add_option("--frame-timeout-ms", timeout_ms_, "Longest wait for any one frame")
        ->check(CLI::Range(1, 600000))
        ->capture_default_str();
    app.add_flag("--no-prompt", no_prompt_,
                 "Never wait for Enter (by default, on a terminal, it waits before the calibration frame and "
                 "before each position a fisheye camera cannot move to by itself)");
    app.footer(
        "Writes DIR/manifest.json last: a folder without one is an unfinished recording. A progress bar is drawn "
        "when the output is a terminal.\nExit status: 0 recorded; 2 bad usage, a bad config or output folder, "
        "or a device that does not exist; 1 a camera failed while recording (the folder then has no manifest).");
  }

  int run() override {
    const ConfigLoad load = load_config_file(config_file_);
    if (!load.ok()) {
      const std::string report = load.report();
      std::string first = report.substr(0, report.find('\n'));
      if (load.diagnostics.size() > 1) {
        first += fmt::format(" (and {} more; omnilux check-config {} lists them)", load.diagnostics.size() - 1,
                             config_file_);
      }
      std::fprintf(stderr, "omnilux record: %s\n", first.c_str());
      return 2;
    }
    settings_.frame_timeout = std::chrono::milliseconds(timeout_ms_);
    settings_.prompt = !no_prompt_ && ::isatty(STDIN_FILENO) == 1;

    Result<RecordingWriter> writer = RecordingWriter::create(out_dir_, "omnilux record " OMNILUX_VERSION);
    if (!writer.ok()) return report(writer.error());
    writer->set_time_origin(now_ns());
    writer->set_source({{"config", fs::absolute(config_file_).lexically_normal().string()}});

    std::vector<OpenCamera> cameras;
    for (const CameraOptions& options : load.config->cameras) {
      OpenCamera c{resolved(options, config_file_), nullptr};
      Result<std::unique_ptr<Camera>> made = make_camera(c.options);
      if (!made.ok()) return report(made.error());
      c.camera = std::move(made).value();
      if (Status s = c.camera->open_and_configure(); !s) return report(s.error());
      if (Status s = writer->add_camera(recorded_camera(*c.camera)); !s) return report(s.error());
      cameras.push_back(std::move(c));
    }
    const RigConfig config = with_resolved_paths(*load.config, config_file_);
    Recorder recorder(settings_, config, *writer);
    if (Status s = recorder.run(cameras); !s) return report(s.error());
    for (OpenCamera& c : cameras) c.camera->close();
    if (Status s = writer->finish(); !s) return report(s.error());
    std::printf("recorded %d frames of %zu cameras to %s%s\n", recorder.frames_written(), cameras.size(),
                out_dir_.c_str(),
                recorder.frames_skipped() ? fmt::format(" ({} invalid frames skipped)", recorder.frames_skipped()).c_str()
                                          : "");
    return 0;
  }

 private:
  int report(const Failure& failure) {
    std::fprintf(stderr, "omnilux record: %s\n", failure.message.c_str());
    return exit_status(failure.code);
  }

  std::string config_file_;
  std::string out_dir_;
  RecordSettings settings_;
  int timeout_ms_ = 3000;
  bool no_prompt_ = false;
};

}  // namespace

std::unique_ptr<Command> make_record_command() { return std::make_unique<RecordCommand>(); }

}  // namespace omnilux
