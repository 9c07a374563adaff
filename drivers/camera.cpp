#include "drivers/camera.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "core/log.h"
#include "core/strings.h"

namespace omnilux {
namespace {

// A device reports the exposure it applied in its own units (sensor lines, 1 µs steps),
// so read-back and per-frame metadata of the same setting may differ by rounding; the
// backend's CameraCapabilities::exposure_match_rel (0.1 % by default: far above that
// rounding and far below the spacing of any useful bracket, a third of a stop is 26 %).
bool exposure_matches(double reported_us, double applied_us, double match_rel) {
  return std::abs(reported_us - applied_us) <= match_rel * applied_us;
}

std::shared_ptr<spdlog::logger> logger() { return module_logger("drivers"); }

std::string geometry(int width, int height, PixelFormat format) {
  return fmt::format("{}x{} {}", width, height, pixel_format_name(format));
}

}  // namespace

std::string_view camera_state_name(CameraState state) {
  switch (state) {
    case CameraState::kClosed: return "closed";
    case CameraState::kOpened: return "opened";
    case CameraState::kConfigured: return "configured";
    case CameraState::kStreaming: return "streaming";
  }
  return "?";
}

Camera::Camera(CameraOptions options, std::unique_ptr<CameraBackend> backend)
    : options_(std::move(options)), backend_(std::move(backend)) {
  backend_->camera_ = this;
}

Camera::~Camera() { close(); }

std::string Camera::describe() const {
  return fmt::format("camera '{}' ({})", options_.name, backend_->device_description());
}

Failure Camera::device_error(ErrorCode code, const std::string& what) const {
  return fail(code, describe() + ": " + what);
}

Failure Camera::named(Failure failure) const {
  const std::string prefix = "camera '" + options_.name + "'";
  if (failure.message.rfind(prefix, 0) != 0) failure.message = describe() + ": " + failure.message;
  return failure;
}

Status Camera::require_state(std::initializer_list<CameraState> allowed, std::string_view operation) const {
  const CameraState now = state_.load();
  std::vector<std::string> names;
  for (CameraState s : allowed) {
    if (s == now) return {};
    names.emplace_back(camera_state_name(s));
  }
  return device_error(ErrorCode::kInvalidArgument, fmt::format("{} needs the camera {}, it is {}", operation,
                                                                join(names, " or "), camera_state_name(now)));
}

// ---- the backend's defaults and what its Camera lends it ---------------------------------

const CameraOptions& CameraBackend::options() const { return camera_->options(); }
const std::string& CameraBackend::name() const { return camera_->name(); }
CameraState CameraBackend::state() const { return camera_->state(); }
std::string CameraBackend::describe() const { return camera_->describe(); }

Failure CameraBackend::device_error(ErrorCode code, const std::string& what) const {
  return camera_->device_error(code, what);
}

void CameraBackend::set_backpressure(bool on) { camera_->queue_.set_backpressure(on); }

std::string CameraBackend::device_description() const {
  const std::string kind(driver_kind_name(options().driver));
  return options().device.empty() ? kind + ", first device found" : kind + " " + options().device;
}

Result<AppliedControl> CameraBackend::set_gain_device(double) {
  return device_error(ErrorCode::kUnsupported, "unsupported control: gain");
}

Status CameraBackend::select_position_device(const CapturePosition&) { return {}; }

Status CameraBackend::select_calibration_view_device(int) { return {}; }

// ---- lifecycle ----------------------------------------------------------------------------

Status Camera::open() {
  if (Status s = require_state({CameraState::kClosed}, "open"); !s) return s;
  if (Status s = backend_->open_device(); !s) return named(s.error());
  capabilities_ = backend_->query_capabilities();
  state_ = CameraState::kOpened;
  logger()->debug("{}: opened", describe());
  return {};
}

ConfigCheck Camera::validate(const StreamConfig& requested) const {
  ConfigCheck check;
  check.config = requested;
  auto invalid = [&](std::string reason) {
    check.status = ConfigStatus::kInvalid;
    check.message = std::move(reason);
    return check;
  };
  if (Status s = require_state({CameraState::kOpened, CameraState::kConfigured, CameraState::kStreaming},
                               "validate");
      !s) {
    return invalid(s.error().message);
  }
  if (requested.width < 0 || requested.height < 0) return invalid("width and height must not be negative");
  if ((requested.width == 0) != (requested.height == 0)) return invalid("set width and height together");
  if (!(requested.frame_rate_hz > 0) || !std::isfinite(requested.frame_rate_hz)) {
    return invalid("frame_rate_hz must be positive");
  }
  if (!(requested.exposure_us >= 0) || !std::isfinite(requested.exposure_us)) {
    return invalid("exposure_us must be a finite non-negative time");
  }
  if (!(requested.gain > 0) || !std::isfinite(requested.gain)) return invalid("gain must be positive");

  if (Status s = backend_->validate_device(check.config); !s) return invalid(s.error().message);
  const StreamConfig& c = check.config;
  if (c.width <= 0 || c.height <= 0 || !(c.frame_rate_hz > 0) || !(c.gain > 0) || !(c.exposure_us >= 0)) {
    return invalid(fmt::format("the backend proposed an unusable stream ({}, {} Hz, exposure {} us, gain {})",
                               geometry(c.width, c.height, c.pixel_format), c.frame_rate_hz, c.exposure_us,
                               c.gain));
  }
  check.message = describe_adjustments(requested, c);
  check.status = check.message.empty() ? ConfigStatus::kValid : ConfigStatus::kAdjusted;
  return check;
}

Status Camera::configure(const StreamConfig& requested) {
  if (Status s = require_state({CameraState::kOpened, CameraState::kConfigured}, "configure"); !s) return s;
  const ConfigCheck check = validate(requested);
  if (check.status == ConfigStatus::kInvalid) {
    return named(fail(ErrorCode::kUnsupported, "cannot configure the stream: " + check.message));
  }
  if (check.status == ConfigStatus::kAdjusted) logger()->info("{}: configuration adjusted: {}", describe(), check.message);
  if (Status s = backend_->configure_device(check.config); !s) return named(s.error());
  configured_ = check.config;
  {
    std::lock_guard lock(epochs_mutex_);
    epochs_ = {ControlEpoch{next_epoch_id_++, 0, false, configured_.exposure_us, configured_.exposure_us,
                            configured_.gain}};
  }
  state_ = CameraState::kConfigured;
  return {};
}

Status Camera::open_and_configure() {
  if (Status s = open(); !s) return s;
  return configure(StreamConfig::from_options(options_));
}

Status Camera::start() {
  if (Status s = require_state({CameraState::kConfigured}, "start"); !s) return s;
  queue_.reset();
  {
    std::lock_guard lock(epochs_mutex_);
    // What is in effect now applies from the first frame of the new stream on.
    ControlEpoch current = epochs_.back();
    current.first_sequence = 0;
    current.anchored = false;
    epochs_ = {current};
    last_sequence_.reset();
  }
  if (Status s = backend_->start_device(); !s) return named(s.error());
  acquisition_ = std::jthread([this](std::stop_token stop) { acquisition_loop(stop); });
  state_ = CameraState::kStreaming;
  return {};
}

void Camera::stop() {
  if (state_.load() != CameraState::kStreaming) return;
  acquisition_.request_stop();
  if (acquisition_.joinable()) acquisition_.join();
  backend_->stop_device();
  queue_.close(device_error(ErrorCode::kCancelled, "stopped"));
  state_ = CameraState::kConfigured;
}

void Camera::close() {
  stop();
  if (state_.load() == CameraState::kClosed) return;
  backend_->close_device();
  position_index_.reset();
  state_ = CameraState::kClosed;
}

// ---- the acquisition thread ---------------------------------------------------------------

void Camera::acquisition_loop(const std::stop_token& stop) {
  while (!stop.stop_requested()) {
    Result<Frame> acquired = backend_->acquire_frame_device(stop);
    if (stop.stop_requested()) break;
    if (!acquired.ok()) {
      const ErrorCode code = acquired.error().code;
      if (code == ErrorCode::kTimeout) continue;
      if (code == ErrorCode::kCancelled) break;
      if (code != ErrorCode::kInvalidFrame) {
        Failure terminal = named(acquired.error());
        logger()->error("{}", terminal.message);
        queue_.close(std::move(terminal));
        return;
      }
      ++invalid_;
      queue_.push(named(acquired.error()), stop);
      continue;
    }
    Result<Frame> admitted = admit(std::move(acquired));
    if (admitted.ok()) ++delivered_;
    else ++invalid_;
    queue_.push(std::move(admitted), stop);
  }
}

Result<Frame> Camera::admit(Result<Frame> acquired) {
  Frame frame = std::move(acquired).value();
  ControlEpoch epoch;
  {
    std::lock_guard lock(epochs_mutex_);
    if (last_sequence_ && frame.sequence <= *last_sequence_) {
      return device_error(ErrorCode::kInvalidFrame,
                          fmt::format("frame sequence {} does not follow {}", frame.sequence, *last_sequence_));
    }
    if (!last_sequence_) {
      for (ControlEpoch& e : epochs_) {
        e.first_sequence += frame.sequence;
        e.anchored = true;
      }
    } else if (frame.sequence > *last_sequence_ + 1) {
      lost_ += frame.sequence - *last_sequence_ - 1;
    }
    last_sequence_ = frame.sequence;
    epoch = epochs_.front();
    for (const ControlEpoch& e : epochs_) {
      if (e.anchored && e.first_sequence <= frame.sequence) epoch = e;
    }
  }
  const StreamConfig& c = configured_;
  if (frame.image.empty()) {
    return device_error(ErrorCode::kInvalidFrame, fmt::format("frame {} has no pixels", frame.sequence));
  }
  if (frame.pixel_format != c.pixel_format || frame.width != c.width || frame.height != c.height ||
      frame.image.cols != c.width || frame.image.rows != c.height) {
    return device_error(ErrorCode::kInvalidFrame,
                        fmt::format("frame {} is {} ({}x{} pixels), configured {}", frame.sequence,
                                    geometry(frame.width, frame.height, frame.pixel_format), frame.image.cols,
                                    frame.image.rows, geometry(c.width, c.height, c.pixel_format)));
  }
  if (frame.image.type() != pixel_format_cv_type(c.pixel_format)) {
    return device_error(ErrorCode::kInvalidFrame,
                        fmt::format("frame {} has {} channel(s) of {} bytes, {} needs {} of {}", frame.sequence,
                                    frame.image.channels(), frame.image.elemSize1(), pixel_format_name(c.pixel_format),
                                    pixel_format_channels(c.pixel_format),
                                    pixel_format_bit_depth(c.pixel_format) / 8));
  }
  if (frame.requested_exposure_us <= 0) frame.requested_exposure_us = epoch.requested_exposure_us;
  if (!capabilities_.exposure_metadata || !(frame.exposure_us > 0)) frame.exposure_us = epoch.exposure_us;
  if (!capabilities_.exposure_metadata || !(frame.gain > 0)) frame.gain = epoch.gain;
  if (frame.timestamp_ns == 0) {
    frame.timestamp_ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
            .count();
  }
  frame.camera = options_.name;
  return frame;
}

// ---- consuming frames ---------------------------------------------------------------------

Result<Frame> Camera::next_frame(std::chrono::milliseconds timeout) {
  if (Status s = require_state({CameraState::kStreaming}, "next_frame"); !s) return s.error();
  std::optional<Result<Frame>> entry = queue_.pop(timeout);
  if (!entry) return device_error(ErrorCode::kTimeout, fmt::format("no frame within {} ms", timeout.count()));
  return std::move(*entry);
}

// ---- controls -----------------------------------------------------------------------------

void Camera::push_epoch(ControlEpoch epoch, std::optional<std::uint64_t> exact_first_sequence) {
  const auto latency = static_cast<std::uint64_t>(std::max(capabilities_.exposure_latency_frames, 0));
  epoch.id = next_epoch_id_++;
  if (state_.load() != CameraState::kStreaming) {
    epoch.first_sequence = 0;  // from the first frame of the next stream
    epoch.anchored = false;
  } else if (last_sequence_ && exact_first_sequence) {
    epoch.first_sequence = std::max(*exact_first_sequence, *last_sequence_ + 1);
    epoch.anchored = true;
  } else if (last_sequence_) {
    // Read after the device accepted the value, so frames admitted meanwhile only make
    // the estimate later; +2: the frame the acquisition thread may hold, then the next.
    epoch.first_sequence = *last_sequence_ + 2 + latency;
    epoch.anchored = true;
  } else {
    epoch.first_sequence = 1 + latency;  // no frame yet: counted from the first one
    epoch.anchored = false;
  }
  // Epochs the new one overtakes can no longer tag any frame.
  while (!epochs_.empty() && epochs_.back().first_sequence >= epoch.first_sequence) epochs_.pop_back();
  epochs_.push_back(epoch);
  // Keep only what a queued or in-flight frame can still need.
  const std::size_t keep = queue_.capacity() + latency + 4;
  if (epochs_.size() > keep) epochs_.erase(epochs_.begin(), epochs_.end() - static_cast<std::ptrdiff_t>(keep));
}

std::optional<std::uint64_t> Camera::epoch_start(std::uint64_t id) const {
  std::lock_guard lock(epochs_mutex_);
  for (const ControlEpoch& e : epochs_) {
    if (e.id == id) return e.anchored ? std::optional(e.first_sequence) : std::nullopt;
  }
  return std::nullopt;
}

Result<Camera::ControlEpoch> Camera::apply_exposure(double requested_us) {
  Result<AppliedControl> applied = backend_->set_exposure_device(requested_us);
  if (!applied.ok()) return named(applied.error());
  if (!(applied->value > 0) || !std::isfinite(applied->value)) {
    return device_error(ErrorCode::kInternal, fmt::format("the backend applied exposure {} us for a request of {} us",
                                                          applied->value, requested_us));
  }
  std::lock_guard lock(epochs_mutex_);
  ControlEpoch epoch = epochs_.back();
  epoch.requested_exposure_us = requested_us;
  epoch.exposure_us = applied->value;
  push_epoch(epoch, applied->first_sequence);
  return epochs_.back();
}

Status Camera::set_exposure(double exposure_us) {
  if (Status s = require_state({CameraState::kConfigured, CameraState::kStreaming}, "set_exposure"); !s) return s;
  if (!(exposure_us > 0) || !std::isfinite(exposure_us)) {
    return device_error(ErrorCode::kInvalidArgument, fmt::format("exposure {} us is not positive", exposure_us));
  }
  Result<ControlEpoch> epoch = apply_exposure(exposure_us);
  if (!epoch.ok()) return epoch.error();
  configured_.exposure_us = epoch->exposure_us;
  return {};
}

Status Camera::set_gain(double gain) {
  if (Status s = require_state({CameraState::kConfigured, CameraState::kStreaming}, "set_gain"); !s) return s;
  if (!(gain > 0) || !std::isfinite(gain)) {
    return device_error(ErrorCode::kInvalidArgument, fmt::format("gain {} is not positive", gain));
  }
  if (!capabilities_.gain_control) return device_error(ErrorCode::kUnsupported, "unsupported control: gain");
  Result<AppliedControl> applied = backend_->set_gain_device(gain);
  if (!applied.ok()) return named(applied.error());
  if (!(applied->value > 0) || !std::isfinite(applied->value)) {
    return device_error(ErrorCode::kInternal, fmt::format("the backend applied gain {} for {}", applied->value, gain));
  }
  std::lock_guard lock(epochs_mutex_);
  ControlEpoch epoch = epochs_.back();
  epoch.gain = applied->value;
  push_epoch(epoch, applied->first_sequence);
  configured_.gain = applied->value;
  return {};
}

// ---- brackets -----------------------------------------------------------------------------

Result<Frame> Camera::next_bracket_frame(const BracketOptions& bracket) {
  if (!bracket.stop.stop_possible()) return next_frame(bracket.frame_timeout);
  const auto deadline = std::chrono::steady_clock::now() + bracket.frame_timeout;
  for (;;) {
    if (bracket.stop.stop_requested()) return device_error(ErrorCode::kCancelled, "bracket cancelled: stopping");
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    Result<Frame> frame = next_frame(std::clamp(left, std::chrono::milliseconds(0), kCameraStopPoll));
    if (frame.ok() || frame.error().code != ErrorCode::kTimeout) return frame;
    if (left <= kCameraStopPoll) {
      return device_error(ErrorCode::kTimeout, fmt::format("no frame within {} ms", bracket.frame_timeout.count()));
    }
  }
}

Result<Frame> Camera::take_bracket_frame(const ControlEpoch& epoch, const BracketOptions& bracket) {
  int settling = 0;
  for (;;) {
    Result<Frame> frame = next_bracket_frame(bracket);
    if (!frame.ok()) return frame;
    const std::optional<std::uint64_t> gate = epoch_start(epoch.id);
    if (!gate || frame->sequence < *gate) {
      ++discarded_;  // exposed before the new exposure could take effect
      continue;
    }
    if (!exposure_matches(frame->exposure_us, epoch.exposure_us, capabilities_.exposure_match_rel)) {
      ++discarded_;
      if (++settling > bracket.max_settle_frames) {
        return device_error(ErrorCode::kInvalidFrame,
                            fmt::format("exposure {} us (requested {} us) not applied after {} frames; "
                                        "frames still report {} us",
                                        epoch.exposure_us, epoch.requested_exposure_us, settling,
                                        frame->exposure_us));
      }
      continue;
    }
    frame->requested_exposure_us = epoch.requested_exposure_us;
    return frame;
  }
}

Result<std::vector<Frame>> Camera::capture_bracket(const std::vector<double>& exposures_us,
                                                   const BracketOptions& bracket) {
  if (Status s = require_state({CameraState::kConfigured, CameraState::kStreaming}, "capture_bracket"); !s) {
    return s.error();
  }
  if (exposures_us.empty()) return device_error(ErrorCode::kInvalidArgument, "a bracket needs exposures");
  for (std::size_t i = 0; i < exposures_us.size(); ++i) {
    if (!(exposures_us[i] > 0) || !std::isfinite(exposures_us[i])) {
      return device_error(ErrorCode::kInvalidArgument,
                          fmt::format("bracket exposure {} us is not positive", exposures_us[i]));
    }
    if (i > 0 && !(exposures_us[i] > exposures_us[i - 1])) {
      return device_error(ErrorCode::kInvalidArgument, "bracket exposures must be strictly increasing");
    }
  }
  const bool started_here = state_.load() == CameraState::kConfigured;
  const double restore_us = configured_.exposure_us;
  if (started_here) {
    if (Status s = start(); !s) return s.error();
  }
  std::vector<Frame> frames;
  Result<std::vector<Frame>> result = [&]() -> Result<std::vector<Frame>> {
    for (double requested : exposures_us) {
      if (bracket.stop.stop_requested()) return device_error(ErrorCode::kCancelled, "bracket cancelled: stopping");
      Result<ControlEpoch> epoch = apply_exposure(requested);
      if (!epoch.ok()) return epoch.error();
      Result<Frame> frame = take_bracket_frame(*epoch, bracket);
      if (!frame.ok()) return frame.error();
      frames.push_back(std::move(frame).value());
    }
    return std::move(frames);
  }();
  if (started_here) stop();
  if (restore_us > 0 && state_.load() != CameraState::kClosed) {
    if (Result<ControlEpoch> r = apply_exposure(restore_us); !r.ok()) {
      logger()->warn("{}", r.error().message);
    }
  }
  return result;
}

// ---- positions and counters ---------------------------------------------------------------

Status Camera::select_position(const std::string& tag) {
  if (Status s = require_state({CameraState::kOpened, CameraState::kConfigured, CameraState::kStreaming},
                               "select_position");
      !s) {
    return s;
  }
  std::vector<std::string> tags;
  for (std::size_t i = 0; i < options_.positions.size(); ++i) {
    if (options_.positions[i].tag != tag) {
      tags.push_back(options_.positions[i].tag);
      continue;
    }
    if (Status s = backend_->select_position_device(options_.positions[i]); !s) return named(s.error());
    position_index_ = i;
    return {};
  }
  return device_error(ErrorCode::kInvalidArgument,
                      fmt::format("has no capture position '{}' (configured: {})", tag,
                                  tags.empty() ? std::string("none") : join(tags, ", ")));
}

Status Camera::select_calibration_view(int index) {
  if (Status s = require_state({CameraState::kOpened, CameraState::kConfigured, CameraState::kStreaming},
                               "select_calibration_view");
      !s) {
    return s;
  }
  if (options_.role != CameraRole::kViewport) {
    return device_error(ErrorCode::kUnsupported, "calibration views are taken by a viewport camera");
  }
  if (index < kBoardOnTable) {
    return device_error(ErrorCode::kInvalidArgument,
                        fmt::format("calibration view {} (views count from 0; {} is the board on the table)", index,
                                    kBoardOnTable));
  }
  if (Status s = backend_->select_calibration_view_device(index); !s) return named(s.error());
  return {};
}

const CapturePosition* Camera::position() const {
  return position_index_ ? &options_.positions[*position_index_] : nullptr;
}

std::optional<std::vector<double>> Camera::recorded_bracket(const std::string& tag) const {
  if (state() == CameraState::kClosed) return std::nullopt;
  return backend_->recorded_bracket_device(tag);
}

CameraStats Camera::stats() const {
  CameraStats s;
  s.delivered = delivered_.load();
  s.dropped = queue_.dropped();
  s.lost = lost_.load();
  s.invalid = invalid_.load();
  s.discarded = discarded_.load();
  return s;
}

}  // namespace omnilux
