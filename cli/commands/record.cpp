// omnilux record: records a recording (drivers/recording.h) from the configured cameras:
// viewport frames, optionally calibration views (the board held at different tilts) and
// a calibration frame from the viewport camera, one bracket per capture position from
// each fisheye camera, all through the drivers' Camera interface and RecordingWriter, so
// whatever any backend delivers reads back through replay.
#include <unistd.h>

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "app/rig_inputs.h"
#include "cli/cli_checks.h"
#include "cli/command.h"
#include "cli/progress_bar.h"
#include "config/loader.h"
#include "core/error.h"
#include "core/log.h"
#include "drivers/camera_registry.h"
#include "drivers/recording_writer.h"
#include "runtime/bracket_capture.h"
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
// Calibration views: enough for any multi-view calibration, few enough to hold the board for.
constexpr int kMaxCalibrationViews = 50;
// Without prompts, the operator has this long to move the board before each view.
constexpr double kMaxViewIntervalS = 600;

struct RecordSettings {
  int viewport_frames = 30;
  int calibration_views = 0;  // the board held at new tilts, before the calibration frame
  std::chrono::duration<double> view_interval{3.0};
  std::chrono::milliseconds frame_timeout{3000};
  bool prompt = false;  // wait for Enter where the operator has to act (board, moving the fisheye)
};

// A whole number from `lo` to `hi`, the whole text; nullopt otherwise.
std::optional<int> parse_whole(const std::string& text, int lo, int hi) {
  int value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || end != text.data() + text.size() || value < lo || value > hi) return std::nullopt;
  return value;
}

// A finite number from `lo` to `hi`, the whole text; nullopt otherwise.
std::optional<double> parse_finite(const std::string& text, double lo, double hi) {
  double value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || end != text.data() + text.size() || !std::isfinite(value) || value < lo || value > hi) {
    return std::nullopt;
  }
  return value;
}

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
        total += settings_.viewport_frames + settings_.calibration_views + 1;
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

  // Where the operator moves the board: waits for Enter when prompting, else the view
  // interval; false when stdin ended.
  bool wait_for_board(const Camera& camera, const std::string& what) {
    if (settings_.prompt) return wait_for_operator(what);
    module_logger("daemon")->info("camera '{}': {} (taken in {:g} s)", camera.name(), what,
                                  settings_.view_interval.count());
    std::this_thread::sleep_for(settings_.view_interval);
    return true;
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
    if (Status s = record_calibration_views(camera); !s) return s;
    // The board on the table for the calibration frame: a camera that poses the board
    // lays it there itself; otherwise the operator does.
    if (Status s = camera.select_calibration_view(Camera::kBoardOnTable); !s) return s;
    if (!camera.capabilities().poses_board) {
      const std::string what = fmt::format("Lay the calibration board on the table in view of '{}'", camera.name());
      if (!(settings_.calibration_views > 0 ? wait_for_board(camera, what) : wait_for_operator(what))) {
        return fail(ErrorCode::kCancelled, "stopped at the prompt (end of input)");
      }
      // Frames queued before the board was laid down show the table without it.
      if (settings_.prompt) {
        camera.stop();
        if (Status s = camera.start(); !s) return s;
      }
    }
    // Exposed for the board (its white must not clip for the photometric link); the
    // frame carries its exposure, which the link relates to the live frames'.
    Result<AutoExposedFrame> calibration = take_auto_exposed_frame(camera, board_wait());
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

  BracketOptions board_wait() const {
    BracketOptions wait;
    wait.frame_timeout = settings_.frame_timeout;
    return wait;
  }

  // The board held at a new tilt for each view, auto-exposed as the calibration frame is.
  // The metering frames are taken after the board is in place (Camera::capture_bracket
  // discards frames exposed before its exposure was set), so none shows the last pose.
  Status record_calibration_views(Camera& camera) {
    const int n = settings_.calibration_views;
    for (int i = 0; i < n; ++i) {
      if (Status s = camera.select_calibration_view(i); !s) return s;
      if (!camera.capabilities().poses_board &&
          !wait_for_board(camera, fmt::format("Hold the calibration board in view of '{}' at a new tilt (view {}/{}), "
                                              "20-45 degrees from the image plane",
                                              camera.name(), i + 1, n))) {
        return fail(ErrorCode::kCancelled, "stopped at the prompt (end of input)");
      }
      Result<AutoExposedFrame> view = take_auto_exposed_frame(camera, board_wait());
      if (!view.ok()) return view.error();
      module_logger("daemon")->info("camera '{}': calibration view {}/{} auto-exposed at {:g} us in {} frames{}",
                                    camera.name(), i + 1, n, view->frame.exposure_us, view->tried_us.size(),
                                    view->converged ? "" : " (not converged)");
      if (Status s = add(view->frame, FrameRole::kCalibrationView, "",
                         fmt::format("{} calibration view {}/{}", camera.name(), i + 1, n));
          !s) {
        return s;
      }
    }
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
        ->check(within(0, 100000))
        ->capture_default_str();
    app.add_option("--calibration-views", calibration_views_,
                   fmt::format("Views of the board held at different tilts (20-45 degrees) to record before the "
                               "calibration frame, for the viewport's intrinsics from several views (0 to {})",
                               kMaxCalibrationViews))
        ->type_name("N")
        ->capture_default_str();
    app.add_option("--view-interval-s", view_interval_s_,
                   fmt::format("Without prompts, seconds the operator has to move the board before each view and "
                               "before the calibration frame after views (0 to {:g}; a camera that poses the board "
                               "itself, the sim, does not wait)",
                               kMaxViewIntervalS))
        ->type_name("S")
        ->capture_default_str();
    app.add_option("--frame-timeout-ms", timeout_ms_, "Longest wait for any one frame")
        ->check(within(1, 600000, "ms"))
        ->capture_default_str();
    app.add_flag("--no-prompt", no_prompt_,
                 "Never wait for Enter (by default, on a terminal, it waits before each calibration view and the "
                 "calibration frame where the operator moves the board, and before each position a fisheye camera "
                 "cannot move to by itself)");
    app.footer(
        "Writes DIR/manifest.json last: a folder without one is an unfinished recording. A progress bar is drawn "
        "when the output is a terminal.\nExit status: 0 recorded; 2 bad usage, a bad config or output folder, "
        "or a device that does not exist; 1 a camera failed while recording (the folder then has no manifest).");
  }

  int run() override {
    const std::optional<int> views = parse_whole(calibration_views_, 0, kMaxCalibrationViews);
    if (!views) {
      return usage(fmt::format("--calibration-views must be a whole number from 0 to {}, not '{}'",
                               kMaxCalibrationViews, calibration_views_));
    }
    const std::optional<double> interval = parse_finite(view_interval_s_, 0, kMaxViewIntervalS);
    if (!interval) {
      return usage(fmt::format("--view-interval-s must be a number of seconds from 0 to {:g}, not '{}'",
                               kMaxViewIntervalS, view_interval_s_));
    }
    settings_.calibration_views = *views;
    settings_.view_interval = std::chrono::duration<double>(*interval);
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
  int usage(const std::string& message) {
    std::fprintf(stderr, "omnilux record: %s\n", message.c_str());
    return 2;
  }

  std::string config_file_;
  std::string out_dir_;
  RecordSettings settings_;
  int timeout_ms_ = 3000;
  // Parsed in run(), so that a bad value is one line like every other usage error.
  std::string calibration_views_ = "0";
  std::string view_interval_s_ = "3";
  bool no_prompt_ = false;
};

}  // namespace

std::unique_ptr<Command> make_record_command() { return std::make_unique<RecordCommand>(); }

}  // namespace omnilux
