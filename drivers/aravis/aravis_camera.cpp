#include "drivers/aravis/aravis_camera.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <optional>
#include <thread>

#include <arv.h>
#include <fmt/format.h>

#include "core/log.h"
#include "core/strings.h"

namespace omnilux {
namespace {

using Clock = std::chrono::steady_clock;

// Read-back values of one setting differ only by float rounding in the GenICam
// converters; a real change of exposure is orders of magnitude larger.
constexpr double kExposureReadbackRel = 1e-6;
// How long opening a GigE Vision camera that does not answer takes Aravis to give up.
constexpr auto kConnectTimeout = std::chrono::milliseconds(3000);
// How long past the moment the acquisition thread declares a triggered frame lost
// (trigger_overdue) the controlling thread waits for that verdict: time for that
// thread to be scheduled on a loaded machine (it polls every 5 ms, but a starved host
// or a sanitizer can hold it off for more than a second). A verdict never comes only if
// the thread is stuck, so the margin only bounds that case.
constexpr auto kInFlightVerdictMargin = std::chrono::milliseconds(5000);

std::shared_ptr<spdlog::logger> logger() { return module_logger("drivers"); }

struct FormatEntry {
  PixelFormat format;
  ArvPixelFormat arv;
};

constexpr std::array<FormatEntry, 13> kFormats = {{
    {PixelFormat::kMono8, ARV_PIXEL_FORMAT_MONO_8},
    {PixelFormat::kMono16, ARV_PIXEL_FORMAT_MONO_16},
    {PixelFormat::kRgb8, ARV_PIXEL_FORMAT_RGB_8_PACKED},
    {PixelFormat::kBgr8, ARV_PIXEL_FORMAT_BGR_8_PACKED},
    {PixelFormat::kBayerRg8, ARV_PIXEL_FORMAT_BAYER_RG_8},
    {PixelFormat::kBayerGb8, ARV_PIXEL_FORMAT_BAYER_GB_8},
    {PixelFormat::kBayerGr8, ARV_PIXEL_FORMAT_BAYER_GR_8},
    {PixelFormat::kBayerBg8, ARV_PIXEL_FORMAT_BAYER_BG_8},
    {PixelFormat::kBayerRg16, ARV_PIXEL_FORMAT_BAYER_RG_16},
    {PixelFormat::kBayerGb16, ARV_PIXEL_FORMAT_BAYER_GB_16},
    {PixelFormat::kBayerGr16, ARV_PIXEL_FORMAT_BAYER_GR_16},
    {PixelFormat::kBayerBg16, ARV_PIXEL_FORMAT_BAYER_BG_16},
    {PixelFormat::kYuyv, ARV_PIXEL_FORMAT_YUV_422_YUYV_PACKED},
}};

ArvPixelFormat to_arv(PixelFormat format) {
  for (const FormatEntry& e : kFormats) {
    if (e.format == format) return e.arv;
  }
  return ARV_PIXEL_FORMAT_MONO_8;
}

// Owns a GError; `take()` hands its address to an Aravis call.
class GErrorHolder {
 public:
  ~GErrorHolder() { reset(); }
  GError** out() {
    reset();
    return &error_;
  }
  explicit operator bool() const { return error_ != nullptr; }
  std::string message() const { return error_ ? error_->message : ""; }
  // The control channel is gone: the device no longer answers, or refuses us control.
  bool lost_control() const {
    return error_ && error_->domain == arv_device_error_quark() &&
           (error_->code == ARV_DEVICE_ERROR_TIMEOUT || error_->code == ARV_DEVICE_ERROR_NOT_CONNECTED ||
            error_->code == ARV_DEVICE_ERROR_TRANSFER_ERROR || error_->code == ARV_DEVICE_ERROR_NOT_CONTROLLER);
  }
  void reset() {
    if (error_) g_error_free(error_);
    error_ = nullptr;
  }

 private:
  GError* error_ = nullptr;
};

Failure arv_failure(const GErrorHolder& e, const std::string& what) {
  if (e.lost_control()) return fail(ErrorCode::kDisconnected, "control channel lost while " + what + ": " + e.message());
  return fail(ErrorCode::kIo, what + " failed: " + e.message());
}

template <class T>
struct GObjectDeleter {
  void operator()(T* p) const {
    if (p) g_object_unref(p);
  }
};
using CameraPtr = std::unique_ptr<ArvCamera, GObjectDeleter<ArvCamera>>;
using StreamPtr = std::unique_ptr<ArvStream, GObjectDeleter<ArvStream>>;
using ChunkParserPtr = std::unique_ptr<ArvChunkParser, GObjectDeleter<ArvChunkParser>>;

// The camera's pixel formats by GenICam name.
std::vector<std::string> pixel_format_names(ArvCamera* camera) {
  GError* error = nullptr;
  guint n = 0;
  const char** strings = arv_camera_dup_available_pixel_formats_as_strings(camera, &n, &error);
  if (error) g_error_free(error);
  std::vector<std::string> out;
  for (guint i = 0; strings && i < n; ++i) out.emplace_back(strings[i]);
  g_free(strings);
  return out;
}

// The unit of the Gain feature: GenICam cameras mostly speak dB.
bool gain_in_db(ArvCamera* camera) {
  ArvGcNode* node = arv_device_get_feature(arv_camera_get_device(camera), "Gain");
  if (!node || !ARV_IS_GC_FLOAT(node)) return false;
  const char* unit = arv_gc_float_get_unit(ARV_GC_FLOAT(node));
  return unit && std::strcmp(unit, "dB") == 0;
}

double gain_to_device(double linear, bool db) { return db ? 20.0 * std::log10(linear) : linear; }
double gain_from_device(double value, bool db) { return db ? std::pow(10.0, value / 20.0) : value; }

struct CameraFacts {
  bool software_trigger = false;
  bool exposure_auto = false;
  bool gain = false;
  bool gain_auto = false;
  bool gain_db = false;
  bool frame_rate = false;
  bool exposure_chunk = false;
  double exposure_min_us = 0, exposure_max_us = 0;  // ExposureTime's bounds; 0: unreadable
};

CameraFacts query_facts(ArvCamera* camera) {
  CameraFacts f;
  GErrorHolder e;
  f.software_trigger = arv_camera_is_software_trigger_supported(camera, e.out()) && !e;
  f.exposure_auto = arv_camera_is_exposure_auto_available(camera, e.out()) && !e;
  f.gain = arv_camera_is_gain_available(camera, e.out()) && !e;
  f.gain_auto = arv_camera_is_gain_auto_available(camera, e.out()) && !e;
  f.frame_rate = arv_camera_is_frame_rate_available(camera, e.out()) && !e;
  f.exposure_chunk = arv_camera_are_chunks_available(camera, e.out()) && !e &&
                     arv_camera_is_feature_available(camera, "ChunkExposureTime", e.out()) && !e;
  f.gain_db = f.gain && gain_in_db(camera);
  double lo = 0, hi = 0;
  arv_camera_get_exposure_time_bounds(camera, &lo, &hi, e.out());
  if (!e && lo >= 0 && hi > lo && std::isfinite(hi)) f.exposure_min_us = std::max(lo, 1e-3), f.exposure_max_us = hi;
  return f;
}

// Opens `device` (empty: the first device Aravis finds).
Result<CameraPtr> connect(const std::string& device) {
  GErrorHolder e;
  CameraPtr camera;
  if (device.rfind("Fake_", 0) == 0 && device.size() > 5) {
    // Aravis's in-process simulated camera, made directly: no interface is searched.
    ArvDevice* fake = arv_fake_device_new(device.substr(5).c_str(), e.out());
    if (fake) {
      camera.reset(arv_camera_new_with_device(fake, e.out()));
      g_object_unref(fake);
    }
  } else {
    camera.reset(arv_camera_new(device.empty() ? nullptr : device.c_str(), e.out()));
  }
  if (!camera) {
    return fail(ErrorCode::kNotFound, device.empty() ? "no Aravis camera found: " + e.message()
                                                     : "cannot open Aravis device '" + device + "': " + e.message());
  }
  return camera;
}


class AravisBackend final : public CameraBackend {
 public:
  explicit AravisBackend(AravisOptions aravis) : aravis_(aravis) {}

  AravisTransportStats transport() const {
    return {lost_buffers_.load(), triggers_.load(), reconnects_.load()};
  }

 protected:
  Status open_device() override {
    Result<CameraPtr> camera = connect(options().device);
    if (!camera.ok()) return camera.error();
    std::lock_guard lock(device_mutex_);
    camera_ = std::move(camera).value();
    GErrorHolder e;
    const char* id = arv_camera_get_device_id(camera_.get(), e.out());
    device_id_ = id && *id ? id : options().device;
    // Reconnect to what was asked for (an address stays an address: no discovery).
    reconnect_id_ = options().device.empty() ? device_id_ : options().device;
    const char* model = arv_camera_get_model_name(camera_.get(), e.out());
    model_ = model ? model : "";
    facts_ = query_facts(camera_.get());
    triggered_ = aravis_.use_software_trigger && facts_.software_trigger;
    control_lost_ = false;
    connection_failed_ = false;
    return {};
  }

  void close_device() override {
    std::lock_guard lock(device_mutex_);
    if (camera_ && lost_handler_) g_signal_handler_disconnect(arv_camera_get_device(camera_.get()), lost_handler_);
    lost_handler_ = 0;
    chunk_parser_.reset();
    camera_.reset();
  }

  std::string device_description() const override {
    if (device_id_.empty()) return options().device.empty() ? "aravis, first device found" : "aravis " + options().device;
    return "aravis " + device_id_ + (model_.empty() ? "" : " '" + model_ + "'");
  }

  CameraCapabilities query_capabilities() const override {
    CameraCapabilities c;
    c.exposure_metadata = triggered_ || facts_.exposure_chunk;
    c.exposure_latency_frames = c.exposure_metadata ? 0 : aravis_.exposure_latency_frames;
    c.gain_control = facts_.gain;
    c.min_exposure_us = facts_.exposure_min_us;
    c.max_exposure_us = facts_.exposure_max_us;
    return c;
  }

  Status validate_device(StreamConfig& config) const override {
    std::lock_guard lock(device_mutex_);
    ArvCamera* cam = camera_.get();
    GErrorHolder e;
    guint n = 0;
    gint64* formats = arv_camera_dup_available_pixel_formats(cam, &n, e.out());
    if (e) return arv_failure(e, "listing pixel formats");
    const ArvPixelFormat wanted = to_arv(config.pixel_format);
    bool available = false;
    for (guint i = 0; i < n; ++i) available = available || static_cast<ArvPixelFormat>(formats[i]) == wanted;
    g_free(formats);
    if (!available) {
      const std::vector<std::string> names = pixel_format_names(cam);
      return fail(ErrorCode::kUnsupported, fmt::format("pixel format {} is not offered (the camera has {})",
                                                       pixel_format_name(config.pixel_format), join(names, ", ")));
    }
    if (config.width == 0) {
      gint x, y, w, h;
      arv_camera_get_region(cam, &x, &y, &w, &h, e.out());
      if (e) return arv_failure(e, "reading the region");
      config.width = w;
      config.height = h;
    }
    auto fit = [&](int value, const char* what, void (*bounds)(ArvCamera*, gint*, gint*, GError**),
                   gint (*increment)(ArvCamera*, GError**)) -> Result<int> {
      gint lo = 0, hi = 0;
      bounds(cam, &lo, &hi, e.out());
      if (e) return arv_failure(e, std::string("reading the ") + what + " bounds");
      const gint step = std::max<gint>(increment(cam, e.out()), 1);
      e.reset();
      const int clamped = std::clamp(value, static_cast<int>(lo), static_cast<int>(hi));
      return lo + (clamped - lo) / step * step;
    };
    Result<int> w = fit(config.width, "width", arv_camera_get_width_bounds, arv_camera_get_width_increment);
    if (!w.ok()) return w.error();
    Result<int> h = fit(config.height, "height", arv_camera_get_height_bounds, arv_camera_get_height_increment);
    if (!h.ok()) return h.error();
    config.width = *w;
    config.height = *h;

    double lo = 0, hi = 0;
    if (config.exposure_us > 0) {
      arv_camera_get_exposure_time_bounds(cam, &lo, &hi, e.out());
      if (e) return arv_failure(e, "reading the exposure bounds");
      config.exposure_us = std::clamp(config.exposure_us, lo, hi);
    }
    if (facts_.gain) {
      arv_camera_get_gain_bounds(cam, &lo, &hi, e.out());
      if (e) return arv_failure(e, "reading the gain bounds");
      const double device = std::clamp(gain_to_device(config.gain, facts_.gain_db), lo, hi);
      config.gain = gain_from_device(device, facts_.gain_db);
      if (!(config.gain > 0)) config.gain = gain_from_device(std::min(hi, std::max(lo, 1.0)), facts_.gain_db);
    } else if (config.gain != 1.0) {
      return fail(ErrorCode::kUnsupported, "unsupported control: gain");
    }
    if (facts_.frame_rate) {
      arv_camera_get_frame_rate_bounds(cam, &lo, &hi, e.out());
      if (!e) config.frame_rate_hz = std::clamp(config.frame_rate_hz, lo, hi);
    }
    return {};
  }

  Status configure_device(const StreamConfig& config) override {
    std::lock_guard lock(device_mutex_);
    config_ = config;
    return apply_configuration();
  }

  Status start_device() override {
    std::lock_guard lock(device_mutex_);
    next_sequence_.reset();
    return start_stream();
  }

  void stop_device() override {
    std::lock_guard lock(device_mutex_);
    stop_stream();
  }

  Result<Frame> acquire_frame_device(const std::stop_token& stop) override {
    if (!control_lost_.load()) {
      Result<Frame> frame = acquire_once();
      if (frame.ok() || frame.error().code != ErrorCode::kDisconnected) return frame;
      control_lost_ = true;
    }
    if (!loss_reported_) {
      // First the consumer learns of the gap (a bracket in flight fails), then the
      // backend reconnects; controls wait for it meanwhile.
      loss_reported_ = true;
      std::lock_guard lock(device_mutex_);
      reconnecting_ = true;
      return fail(ErrorCode::kInvalidFrame, "control channel lost; reconnecting, frames in between are missing");
    }
    Result<Frame> reconnected = reconnect(stop);
    if (!reconnected.ok() && reconnected.error().code == ErrorCode::kTimeout) loss_reported_ = false;
    return reconnected;
  }

  Result<AppliedControl> set_exposure_device(double exposure_us) override {
    std::unique_lock lock(device_mutex_);
    if (Status s = wait_connected(lock); !s) return s.error();
    if (Status s = wait_no_frame_in_flight(lock); !s) return s.error();
    GErrorHolder e;
    arv_camera_set_exposure_time(camera_.get(), exposure_us, e.out());
    if (e) return lost_if(arv_failure(e, fmt::format("setting the exposure to {} us", exposure_us)));
    const double applied = arv_camera_get_exposure_time(camera_.get(), e.out());
    if (e) return lost_if(arv_failure(e, "reading the exposure back"));
    exposure_us_ = applied;
    config_.exposure_us = applied;
    trigger_wanted_ = true;  // a bracket waits for this frame: take it now
    // Triggered: no frame is in flight, so every frame after the last one taken off the
    // stream is exposed with the new value.
    std::optional<std::uint64_t> first;
    if (triggered_ && last_popped_sequence_) first = *last_popped_sequence_ + 1;
    return AppliedControl{applied, first};
  }

  Result<AppliedControl> set_gain_device(double gain) override {
    std::unique_lock lock(device_mutex_);
    if (Status s = wait_connected(lock); !s) return s.error();
    if (Status s = wait_no_frame_in_flight(lock); !s) return s.error();
    if (!facts_.gain) return fail(ErrorCode::kUnsupported, "unsupported control: gain");
    GErrorHolder e;
    arv_camera_set_gain(camera_.get(), gain_to_device(gain, facts_.gain_db), e.out());
    if (e) return lost_if(arv_failure(e, fmt::format("setting the gain to {}", gain)));
    const double applied = gain_from_device(arv_camera_get_gain(camera_.get(), e.out()), facts_.gain_db);
    if (e) return lost_if(arv_failure(e, "reading the gain back"));
    gain_ = applied;
    config_.gain = applied;
    return AppliedControl{applied, std::nullopt};
  }

 private:
  // Acquisition thread: one trigger (when due) and one wait for a buffer.
  Result<Frame> acquire_once() {
    if (triggered_) {
      if (Status s = maybe_trigger(); !s) return s.error();
    }

    ArvStream* stream = nullptr;
    {
      std::lock_guard lock(device_mutex_);
      stream = stream_.get();
    }
    if (!stream) return fail(ErrorCode::kRuntime, "no stream");
    // Short waits keep the thread responsive to stop and to exposure changes.
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(stream, triggered_ ? 5000 : 50000);
    if (!buffer) {
      if (triggered_ && trigger_overdue()) return lose_frame("the triggered frame did not arrive");
      return fail(ErrorCode::kTimeout, "no frame yet");
    }
    const ArvBufferStatus status = arv_buffer_get_status(buffer);
    if (status != ARV_BUFFER_STATUS_SUCCESS) {
      arv_stream_push_buffer(stream, buffer);
      return lose_frame(buffer_status_name(status));
    }
    Result<Frame> frame = convert(buffer);
    arv_stream_push_buffer(stream, buffer);
    return frame;
  }


  static const char* buffer_status_name(ArvBufferStatus status) {
    switch (status) {
      case ARV_BUFFER_STATUS_TIMEOUT: return "timeout before all packets arrived";
      case ARV_BUFFER_STATUS_MISSING_PACKETS: return "missing packets";
      case ARV_BUFFER_STATUS_WRONG_PACKET_ID: return "wrong packet id";
      case ARV_BUFFER_STATUS_SIZE_MISMATCH: return "size mismatch";
      case ARV_BUFFER_STATUS_ABORTED: return "aborted";
      case ARV_BUFFER_STATUS_CLEARED: return "cleared";
      default: return "unknown status";
    }
  }

  Failure lost_if(Failure f) {
    if (f.code == ErrorCode::kDisconnected) control_lost_ = true;
    return f;
  }

  static void on_control_lost(ArvDevice*, gpointer self) {
    static_cast<AravisBackend*>(self)->control_lost_ = true;
  }

  // device_mutex_ held.
  Status apply_configuration() {
    ArvCamera* cam = camera_.get();
    GErrorHolder e;
    auto step = [&](const char* what) -> Status {
      if (e) return arv_failure(e, what);
      return {};
    };
    if (arv_camera_is_gv_device(cam)) {
      // The largest packet the path carries (jumbo frames on a GigE link).
      arv_camera_gv_auto_packet_size(cam, e.out());
      if (e) logger()->warn("{}: packet size negotiation failed: {}", describe(), e.message());
      e.reset();
    }
    arv_camera_set_pixel_format(cam, to_arv(config_.pixel_format), e.out());
    if (Status s = step("setting the pixel format"); !s) return s;
    arv_camera_set_region(cam, 0, 0, config_.width, config_.height, e.out());
    if (Status s = step("setting the region"); !s) return s;
    if (facts_.exposure_auto) {
      arv_camera_set_exposure_time_auto(cam, ARV_AUTO_OFF, e.out());
      if (Status s = step("turning ExposureAuto off"); !s) return s;
    }
    if (config_.exposure_us > 0) {
      arv_camera_set_exposure_time(cam, config_.exposure_us, e.out());
      if (Status s = step("setting the exposure"); !s) return s;
    }
    exposure_us_ = arv_camera_get_exposure_time(cam, e.out());
    if (Status s = step("reading the exposure back"); !s) return s;
    if (facts_.gain) {
      if (facts_.gain_auto) {
        arv_camera_set_gain_auto(cam, ARV_AUTO_OFF, e.out());
        if (Status s = step("turning GainAuto off"); !s) return s;
      }
      arv_camera_set_gain(cam, gain_to_device(config_.gain, facts_.gain_db), e.out());
      if (Status s = step("setting the gain"); !s) return s;
      gain_ = gain_from_device(arv_camera_get_gain(cam, e.out()), facts_.gain_db);
      if (Status s = step("reading the gain back"); !s) return s;
    } else {
      gain_ = 1.0;
    }
    if (facts_.frame_rate) {
      arv_camera_set_frame_rate(cam, config_.frame_rate_hz, e.out());
      if (Status s = step("setting the frame rate"); !s) return s;
    }
    if (triggered_) {
      arv_camera_set_trigger(cam, "Software", e.out());
      if (Status s = step("selecting the software trigger"); !s) return s;
    } else {
      arv_camera_clear_triggers(cam, e.out());
      e.reset();  // a camera without triggers has none to clear
    }
    if (facts_.exposure_chunk) {
      arv_camera_set_chunks(cam, "ExposureTime", e.out());
      if (!e) chunk_parser_.reset(arv_camera_create_chunk_parser(cam));
      else logger()->warn("{}: exposure chunks unavailable: {}", describe(), e.message());
      e.reset();
    }
    payload_ = arv_camera_get_payload(cam, e.out());
    if (Status s = step("reading the payload size"); !s) return s;
    if (!lost_handler_) {
      lost_handler_ = g_signal_connect(arv_camera_get_device(cam), "control-lost", G_CALLBACK(on_control_lost), this);
    }
    return {};
  }

  // device_mutex_ held.
  Status start_stream() {
    ArvCamera* cam = camera_.get();
    GErrorHolder e;
    stream_.reset(arv_camera_create_stream(cam, nullptr, nullptr, e.out()));
    if (!stream_) return arv_failure(e, "creating the stream");
    for (int i = 0; i < aravis_.buffer_count; ++i) arv_stream_push_buffer(stream_.get(), arv_buffer_new_allocate(payload_));
    arv_camera_set_acquisition_mode(cam, ARV_ACQUISITION_MODE_CONTINUOUS, e.out());
    if (e) return arv_failure(e, "setting continuous acquisition");
    arv_camera_start_acquisition(cam, e.out());
    if (e) {
      stream_.reset();
      return arv_failure(e, "starting the acquisition");
    }
    in_flight_ = false;
    trigger_wanted_ = true;
    last_frame_ = Clock::now();
    consecutive_lost_ = 0;
    last_popped_sequence_.reset();
    return {};
  }

  // device_mutex_ held.
  void stop_stream() {
    if (camera_ && stream_) {
      GErrorHolder e;
      arv_camera_stop_acquisition(camera_.get(), e.out());
      if (e) logger()->debug("{}: stopping the acquisition: {}", describe(), e.message());
    }
    stream_.reset();
    in_flight_ = false;
    in_flight_changed_.notify_all();
  }

  // Controlling thread, device_mutex_ held through `lock`: while the acquisition thread
  // reconnects, controls wait for it (as long as its attempts can take) instead of failing.
  Status wait_connected(std::unique_lock<std::mutex>& lock) {
    auto budget = std::chrono::milliseconds(0);
    auto backoff = aravis_.reconnect_backoff;
    for (int i = 0; i < aravis_.reconnect_attempts; ++i, backoff *= 2) budget += backoff + kConnectTimeout;
    const auto deadline = Clock::now() + budget;
    // Only the acquisition thread reconnects: without a stream nobody will.
    const bool streaming = state() == CameraState::kStreaming;
    while (streaming && !connection_failed_ && (reconnecting_ || control_lost_.load() || !camera_)) {
      if (in_flight_changed_.wait_until(lock, deadline) == std::cv_status::timeout) break;
    }
    if (connection_failed_ || !camera_ || control_lost_.load()) {
      return fail(ErrorCode::kDisconnected, "control channel lost and not reconnected");
    }
    return {};
  }

  // Controlling thread, device_mutex_ held through `lock`: a triggered frame in flight was
  // exposed with the current value; changing it now would make its tag a guess.
  Status wait_no_frame_in_flight(std::unique_lock<std::mutex>& lock) {
    if (!triggered_) return {};
    const auto deadline = overdue_at() + kInFlightVerdictMargin;
    while (in_flight_) {
      if (in_flight_changed_.wait_until(lock, deadline) == std::cv_status::timeout && in_flight_) {
        return fail(ErrorCode::kTimeout, "the triggered frame in flight did not arrive");
      }
    }
    return {};
  }

  // Acquisition thread: fires a software trigger when a frame is wanted (an exposure was
  // set) or the stream has been idle for a frame period.
  Status maybe_trigger() {
    std::lock_guard lock(device_mutex_);
    if (in_flight_ || !camera_) return {};
    const auto period = std::chrono::duration<double>(1.0 / std::max(config_.frame_rate_hz, 1e-3));
    if (!trigger_wanted_ && Clock::now() - last_frame_ < period) return {};
    GErrorHolder e;
    arv_camera_software_trigger(camera_.get(), e.out());
    if (e) return lost_if(arv_failure(e, "triggering a frame"));
    ++triggers_;
    in_flight_ = true;
    trigger_wanted_ = false;
    triggered_at_ = Clock::now();
    tag_exposure_us_ = exposure_us_;
    tag_gain_ = gain_;
    return {};
  }

  bool trigger_overdue() {
    std::lock_guard lock(device_mutex_);
    // A long exposure delays its frame by that much.
    return in_flight_ && Clock::now() > overdue_at();
  }

  // device_mutex_ held: when the frame in flight is given up (its exposure and the
  // trigger time-out after its trigger).
  Clock::time_point overdue_at() const {
    const auto exposure = std::chrono::microseconds(static_cast<std::int64_t>(tag_exposure_us_));
    return triggered_at_ + aravis_.trigger_timeout + exposure;
  }

  Result<Frame> lose_frame(const std::string& why) {
    ++lost_buffers_;
    int consecutive;
    {
      std::lock_guard lock(device_mutex_);
      if (triggered_) {
        in_flight_ = false;
        trigger_wanted_ = true;  // the same exposure again
        in_flight_changed_.notify_all();
      }
      consecutive = ++consecutive_lost_;
    }
    if (consecutive >= aravis_.max_consecutive_lost) {
      {
        std::lock_guard lock(device_mutex_);
        consecutive_lost_ = 0;
      }
      return fail(ErrorCode::kInvalidFrame,
                  fmt::format("{} frames lost in a row (last: {}); check the link (packet size, MTU, bandwidth)",
                              consecutive, why));
    }
    logger()->debug("{}: frame lost: {}", describe(), why);
    return fail(ErrorCode::kTimeout, "frame lost: " + why);
  }

  // Extends the device's frame id (16 bits on GigE Vision 1.x, restarting after a
  // reconnect) to a sequence that keeps increasing.
  std::uint64_t extend_sequence(std::uint64_t frame_id) {
    if (!next_sequence_) {
      // The first stream starts at the device's own id; a reconnected one after the last.
      next_sequence_ = sequence_base_ == 0 ? frame_id : sequence_base_;
      last_frame_id_ = frame_id;
      return (*next_sequence_)++;
    }
    std::uint64_t step = frame_id > last_frame_id_ ? frame_id - last_frame_id_ : 1;
    if (frame_id <= last_frame_id_) {
      // A 16-bit id wraps from 65535 to 1 (0 is not a valid id).
      if (last_frame_id_ <= 0xffff && last_frame_id_ - frame_id > 0x8000) step = 0xffff - last_frame_id_ + frame_id;
    }
    last_frame_id_ = frame_id;
    *next_sequence_ += step - 1;
    return (*next_sequence_)++;
  }

  Result<Frame> convert(ArvBuffer* buffer) {
    double tag_exposure = 0, tag_gain = 0;
    std::optional<double> readback_us;
    std::optional<Failure> readback_error;
    std::uint64_t sequence = 0;
    {
      std::lock_guard lock(device_mutex_);
      const std::uint64_t id = arv_buffer_get_frame_id(buffer);
      if (next_sequence_ && id < last_frame_id_ && !(last_frame_id_ <= 0xffff && last_frame_id_ - id > 0x8000)) {
        // Frame ids start again: the camera restarted and forgot its configuration.
        if (triggered_) {
          in_flight_ = false;
          in_flight_changed_.notify_all();
        }
        return lost_if(fail(ErrorCode::kDisconnected,
                            fmt::format("control channel lost: the camera restarted (frame id {} after {})", id,
                                        last_frame_id_)));
      }
      sequence = extend_sequence(id);
      last_popped_sequence_ = sequence;
      consecutive_lost_ = 0;
      last_frame_ = Clock::now();
      if (triggered_) {
        tag_exposure = tag_exposure_us_;
        tag_gain = tag_gain_;
        // The exposure must still be what was set when the frame was triggered: a camera
        // that reverted or ignored the change would otherwise pass as bracketed. Read it
        // back before the frame stops being in flight, since from then on the next
        // exposure of the bracket may be written.
        if (camera_) {
          GErrorHolder e;
          readback_us = arv_camera_get_exposure_time(camera_.get(), e.out());
          if (e) readback_error = lost_if(arv_failure(e, "reading the exposure back"));
        }
        in_flight_ = false;
        in_flight_changed_.notify_all();
      }
    }
    if (readback_error) return *readback_error;
    const int width = arv_buffer_get_image_width(buffer);
    const int height = arv_buffer_get_image_height(buffer);
    const ArvPixelFormat format = arv_buffer_get_image_pixel_format(buffer);
    const ArvPixelFormat expected_format = to_arv(config_.pixel_format);
    if (format != expected_format || width != config_.width || height != config_.height) {
      return fail(ErrorCode::kInvalidFrame,
                  fmt::format("frame {} is {}x{} in pixel format 0x{:08x}, configured {}x{} {}", sequence, width,
                              height, static_cast<unsigned>(format), config_.width, config_.height,
                              pixel_format_name(config_.pixel_format)));
    }
    std::size_t size = 0;
    const void* data = arv_buffer_get_image_data(buffer, &size);
    const int type = pixel_format_cv_type(config_.pixel_format);
    const std::size_t row_bytes = static_cast<std::size_t>(width) * CV_ELEM_SIZE(type);
    gint x_padding = 0, y_padding = 0;
    arv_buffer_get_image_padding(buffer, &x_padding, &y_padding);
    const std::size_t stride = row_bytes + static_cast<std::size_t>(std::max(x_padding, 0));
    const std::size_t expected = stride * static_cast<std::size_t>(height);
    if (!data || size < expected) {
      return fail(ErrorCode::kInvalidFrame,
                  fmt::format("short buffer in frame {}: {} of {} bytes", sequence, size, expected));
    }
    Frame frame;
    frame.image = cv::Mat(height, width, type);
    const auto* src = static_cast<const unsigned char*>(data);
    for (int y = 0; y < height; ++y) std::memcpy(frame.image.ptr(y), src + y * stride, row_bytes);
    frame.pixel_format = config_.pixel_format;
    frame.width = width;
    frame.height = height;
    frame.sequence = sequence;
    if (triggered_) {
      if (readback_us && std::abs(*readback_us - tag_exposure) > kExposureReadbackRel * tag_exposure) {
        std::lock_guard lock(device_mutex_);
        exposure_us_ = *readback_us;
        return fail(ErrorCode::kInvalidFrame,
                    fmt::format("exposure not applied in frame {}: set {} us, the camera reports {} us", sequence,
                                tag_exposure, *readback_us));
      }
      frame.exposure_us = tag_exposure;
      frame.gain = tag_gain;
    } else if (chunk_parser_ && arv_buffer_has_chunks(buffer)) {
      GErrorHolder e;
      const double chunk = arv_chunk_parser_get_float_value(chunk_parser_.get(), buffer, "ChunkExposureTime", e.out());
      if (!e) frame.exposure_us = chunk;
    }
    return frame;
  }

  // Acquisition thread: tears the connection down and opens it again with backoff.
  Result<Frame> reconnect(const std::stop_token& stop) {
    {
      std::lock_guard lock(device_mutex_);
      if (connection_failed_) return fail(ErrorCode::kDisconnected, "control channel lost and not reconnected");
      reconnecting_ = true;
      stop_stream();
      if (camera_ && lost_handler_) g_signal_handler_disconnect(arv_camera_get_device(camera_.get()), lost_handler_);
      lost_handler_ = 0;
      camera_.reset();
      chunk_parser_.reset();
      if (next_sequence_) sequence_base_ = *next_sequence_ + 1;
      next_sequence_.reset();
    }
    logger()->warn("{}: control channel lost; reconnecting", describe());
    auto backoff = aravis_.reconnect_backoff;
    std::string last_error;
    for (int attempt = 1; attempt <= aravis_.reconnect_attempts; ++attempt) {
      const auto wake = Clock::now() + backoff;
      while (Clock::now() < wake) {
        if (stop.stop_requested()) {
          end_reconnect(false);
          return fail(ErrorCode::kCancelled, "stopped");
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
      backoff *= 2;
      Result<CameraPtr> camera = connect(reconnect_id_);
      if (!camera.ok()) {
        last_error = camera.error().message;
        continue;
      }
      std::lock_guard lock(device_mutex_);
      camera_ = std::move(camera).value();
      Status s = apply_configuration();
      if (s.ok()) s = start_stream();
      if (!s.ok()) {
        last_error = s.error().message;
        stop_stream();
        camera_.reset();
        continue;
      }
      control_lost_ = false;
      reconnecting_ = false;
      in_flight_changed_.notify_all();
      ++reconnects_;
      logger()->info("{}: reconnected after {} attempt(s)", describe(), attempt);
      return fail(ErrorCode::kTimeout, "reconnected; no frame yet");
    }
    end_reconnect(true);
    return fail(ErrorCode::kDisconnected, fmt::format("control channel lost; {} reconnection attempts failed: {}",
                                                      aravis_.reconnect_attempts, last_error));
  }

  void end_reconnect(bool failed) {
    std::lock_guard lock(device_mutex_);
    reconnecting_ = false;
    connection_failed_ = failed;
    in_flight_changed_.notify_all();
  }

  const AravisOptions aravis_;

  mutable std::mutex device_mutex_;  // guards every call on camera_ and the state below
  std::condition_variable in_flight_changed_;
  CameraPtr camera_;
  StreamPtr stream_;
  ChunkParserPtr chunk_parser_;
  gulong lost_handler_ = 0;
  std::string device_id_, reconnect_id_, model_;
  CameraFacts facts_;
  bool triggered_ = false;
  StreamConfig config_;
  guint payload_ = 0;
  double exposure_us_ = 0, gain_ = 1;
  bool in_flight_ = false, trigger_wanted_ = false;
  bool reconnecting_ = false, connection_failed_ = false;
  Clock::time_point triggered_at_, last_frame_;
  double tag_exposure_us_ = 0, tag_gain_ = 0;
  int consecutive_lost_ = 0;

  std::optional<std::uint64_t> last_popped_sequence_;  // of this stream

  // Acquisition thread only (and under device_mutex_ where it is reset).
  std::optional<std::uint64_t> next_sequence_;
  std::uint64_t sequence_base_ = 0, last_frame_id_ = 0;

  std::atomic<bool> control_lost_{false};
  bool loss_reported_ = false;  // acquisition thread
  std::atomic<std::uint64_t> lost_buffers_{0}, triggers_{0}, reconnects_{0};
};

}  // namespace

Problems AravisOptions::validate() const {
  Problems p;
  if (buffer_count < 2) p.push_back({"buffer_count", "must be at least 2"});
  if (exposure_latency_frames < 0) p.push_back({"exposure_latency_frames", "must not be negative"});
  if (max_consecutive_lost < 1) p.push_back({"max_consecutive_lost", "must be at least 1"});
  if (trigger_timeout.count() <= 0) p.push_back({"trigger_timeout", "must be positive"});
  if (reconnect_attempts < 0) p.push_back({"reconnect_attempts", "must not be negative"});
  if (reconnect_backoff.count() <= 0) p.push_back({"reconnect_backoff", "must be positive"});
  return p;
}

namespace {

// Fills what an open camera tells about itself.
void describe_open_camera(ArvCamera* cam, DeviceInfo& info) {
  GErrorHolder e;
  info.formats = pixel_format_names(cam);
  arv_camera_get_exposure_time_bounds(cam, &info.exposure_min_us, &info.exposure_max_us, e.out());
  info.has_exposure = !e;
  const CameraFacts facts = query_facts(cam);
  info.software_trigger = facts.software_trigger;
  if (facts.gain) {
    double lo = 0, hi = 0;
    arv_camera_get_gain_bounds(cam, &lo, &hi, e.out());
    if (!e) {
      info.has_gain = true;
      info.gain_min = gain_from_device(lo, facts.gain_db);
      info.gain_max = gain_from_device(hi, facts.gain_db);
    }
  }
}

std::string string_or_empty(const char* s) { return s ? std::string(s) : std::string(); }

}  // namespace

std::vector<DeviceInfo> list_aravis_devices() {
  std::vector<DeviceInfo> devices;
  arv_update_device_list();
  const unsigned n = arv_get_n_devices();
  for (unsigned i = 0; i < n; ++i) {
    DeviceInfo info;
    info.id = string_or_empty(arv_get_device_id(i));
    info.vendor = string_or_empty(arv_get_device_vendor(i));
    info.model = string_or_empty(arv_get_device_model(i));
    info.serial = string_or_empty(arv_get_device_serial_nbr(i));
    info.driver = string_or_empty(arv_get_device_protocol(i));
    info.bus = string_or_empty(arv_get_device_address(i));
    GErrorHolder e;
    CameraPtr camera(arv_camera_new(info.id.c_str(), e.out()));
    if (camera) describe_open_camera(camera.get(), info);
    else info.error = e.message();
    devices.push_back(std::move(info));
  }
  return devices;
}

Result<DeviceInfo> query_aravis_device(const std::string& id) {
  Result<CameraPtr> camera = connect(id);
  if (!camera.ok()) return camera.error();
  ArvCamera* cam = camera->get();
  DeviceInfo info;
  GErrorHolder e;
  info.id = id;
  info.vendor = string_or_empty(arv_camera_get_vendor_name(cam, e.out()));
  info.model = string_or_empty(arv_camera_get_model_name(cam, e.out()));
  info.serial = string_or_empty(arv_camera_get_device_serial_number(cam, e.out()));
  info.driver = arv_camera_is_gv_device(cam) ? "GigEVision" : arv_camera_is_uv_device(cam) ? "USB3Vision" : "Fake";
  describe_open_camera(cam, info);
  return info;
}

std::unique_ptr<Camera> make_aravis_camera(const CameraOptions& options, const AravisOptions& aravis) {
  return std::make_unique<Camera>(options, std::make_unique<AravisBackend>(aravis));
}

AravisTransportStats aravis_transport_stats(const Camera& camera) {
  if (const auto* a = dynamic_cast<const AravisBackend*>(&camera.backend())) return a->transport();
  return {};
}

}  // namespace omnilux
