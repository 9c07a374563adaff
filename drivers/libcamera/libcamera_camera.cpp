#include "drivers/libcamera/libcamera_camera.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>

#include <sys/mman.h>

#include <fmt/format.h>
#include <libcamera/libcamera.h>

#include "core/log.h"
#include "core/strings.h"

namespace omnilux {
namespace {

namespace lc = libcamera;

// A sensor integrates whole lines (10 to 30 µs each), so until a frame has told what it
// makes of a new value its metadata may differ from the request by a line or two. 15 %
// covers that from 150 µs on, and stays far below a half-stop bracket step (41 %), so a
// frame still taken with the previous exposure is never accepted.
constexpr double kLineRoundingRel = 0.15;

struct FormatEntry {
  PixelFormat format;
  lc::PixelFormat libcamera;
};

// libcamera names packed RGB after DRM: RGB888 is stored B, G, R in memory.
const std::array<FormatEntry, 12> kFormats = {{
    {PixelFormat::kMono8, lc::formats::R8},
    {PixelFormat::kRgb8, lc::formats::BGR888},
    {PixelFormat::kBgr8, lc::formats::RGB888},
    {PixelFormat::kBayerRg8, lc::formats::SRGGB8},
    {PixelFormat::kBayerGb8, lc::formats::SGBRG8},
    {PixelFormat::kBayerGr8, lc::formats::SGRBG8},
    {PixelFormat::kBayerBg8, lc::formats::SBGGR8},
    {PixelFormat::kBayerRg16, lc::formats::SRGGB16},
    {PixelFormat::kBayerGb16, lc::formats::SGBRG16},
    {PixelFormat::kBayerGr16, lc::formats::SGRBG16},
    {PixelFormat::kBayerBg16, lc::formats::SBGGR16},
    {PixelFormat::kYuyv, lc::formats::YUYV},
}};

std::optional<lc::PixelFormat> to_libcamera(PixelFormat format) {
  for (const FormatEntry& e : kFormats) {
    if (e.format == format) return e.libcamera;
  }
  return std::nullopt;
}

// libcamera allows one CameraManager per process: cameras and listings share it.
std::shared_ptr<lc::CameraManager> camera_manager(std::string* error) {
  static std::mutex mutex;
  static std::weak_ptr<lc::CameraManager> shared;
  std::lock_guard lock(mutex);
  if (auto existing = shared.lock()) return existing;
  std::shared_ptr<lc::CameraManager> manager(new lc::CameraManager, [](lc::CameraManager* m) {
    m->stop();
    delete m;
  });
  if (const int r = manager->start(); r != 0) {
    *error = "the libcamera camera manager did not start: " + std::string(std::strerror(-r));
    return nullptr;
  }
  shared = manager;
  return manager;
}

template <class T>
std::optional<std::pair<T, T>> control_range(const lc::Camera& camera, const lc::ControlId& id) {
  const lc::ControlInfoMap& controls = camera.controls();
  auto it = controls.find(&id);
  if (it == controls.end()) return std::nullopt;
  return std::pair<T, T>(it->second.min().get<T>(), it->second.max().get<T>());
}

lc::StreamRole role_for(PixelFormat format) {
  return pixel_format_is_bayer(format) ? lc::StreamRole::Raw : lc::StreamRole::Viewfinder;
}

class LibcameraBackend final : public CameraBackend {
 public:
  explicit LibcameraBackend(LibcameraOptions libcamera) : libcamera_(libcamera) {}

 protected:
  Status open_device() override {
    std::string error;
    manager_ = camera_manager(&error);
    if (!manager_) return fail(ErrorCode::kRuntime, error);
    if (options().device.empty()) {
      const auto cameras = manager_->cameras();
      if (!cameras.empty()) camera_ = cameras.front();
    } else {
      camera_ = manager_->get(options().device);
    }
    if (!camera_) {
      manager_.reset();
      return fail(ErrorCode::kNotFound, options().device.empty() ? "libcamera sees no camera"
                                                                 : "libcamera has no camera '" + options().device + "'");
    }
    if (const int r = camera_->acquire(); r != 0) {
      camera_.reset();
      manager_.reset();
      return fail(ErrorCode::kRuntime, "cannot acquire the camera (is another process using it?): " +
                                           std::string(std::strerror(-r)));
    }
    camera_->disconnected.connect(this, &LibcameraBackend::on_disconnected);
    exposure_range_ = control_range<std::int32_t>(*camera_, lc::controls::ExposureTime);
    gain_range_ = control_range<float>(*camera_, lc::controls::AnalogueGain);
    return {};
  }

  void close_device() override {
    if (camera_) {
      camera_->disconnected.disconnect(this);
      camera_->release();
    }
    camera_.reset();
    manager_.reset();
  }

  std::string device_description() const override {
    return camera_ ? "libcamera " + camera_->id() : CameraBackend::device_description();
  }

  CameraCapabilities query_capabilities() const override {
    CameraCapabilities c;
    c.exposure_metadata = true;  // every request's metadata says what the sensor did
    c.exposure_latency_frames = 0;
    c.exposure_match_rel = kLineRoundingRel;
    c.gain_control = gain_range_.has_value();
    if (exposure_range_ && exposure_range_->second > 0) {
      c.min_exposure_us = std::max<std::int32_t>(exposure_range_->first, 1);
      c.max_exposure_us = exposure_range_->second;
    }
    return c;
  }

  Status validate_device(StreamConfig& config) const override {
    Result<std::unique_ptr<lc::CameraConfiguration>> generated = generate(config);
    if (!generated.ok()) return generated.error();
    const lc::StreamConfiguration& s = (*generated)->at(0);
    config.width = static_cast<int>(s.size.width);
    config.height = static_cast<int>(s.size.height);
    if (config.exposure_us > 0) {
      if (!exposure_range_) return fail(ErrorCode::kUnsupported, "unsupported control: ExposureTime");
      config.exposure_us = std::clamp<double>(config.exposure_us, exposure_range_->first, exposure_range_->second);
    }
    if (gain_range_) {
      config.gain = std::clamp<double>(config.gain, gain_range_->first, gain_range_->second);
    } else if (config.gain != 1.0) {
      return fail(ErrorCode::kUnsupported, "unsupported control: AnalogueGain");
    }
    return {};
  }

  Status configure_device(const StreamConfig& config) override {
    Result<std::unique_ptr<lc::CameraConfiguration>> generated = generate(config);
    if (!generated.ok()) return generated.error();
    if (const int r = camera_->configure(generated->get()); r != 0) {
      return fail(ErrorCode::kRuntime, "libcamera refused the configuration: " + std::string(std::strerror(-r)));
    }
    configuration_ = std::move(generated).value();
    stream_ = configuration_->at(0).stream();
    stride_ = configuration_->at(0).stride;
    config_ = config;
    std::lock_guard lock(mutex_);
    exposure_us_ = config.exposure_us > 0 ? static_cast<std::int32_t>(std::lround(config.exposure_us)) : 0;
    gain_ = static_cast<float>(config.gain);
    return {};
  }

  Status start_device() override {
    allocator_ = std::make_unique<lc::FrameBufferAllocator>(camera_);
    if (allocator_->allocate(stream_) < 0) {
      allocator_.reset();
      return fail(ErrorCode::kRuntime, "cannot allocate frame buffers");
    }
    for (const std::unique_ptr<lc::FrameBuffer>& buffer : allocator_->buffers(stream_)) {
      const lc::FrameBuffer::Plane& plane = buffer->planes().front();
      void* address = ::mmap(nullptr, plane.length, PROT_READ, MAP_SHARED, plane.fd.get(), plane.offset);
      if (address == MAP_FAILED) {
        const int err = errno;
        release_buffers();
        return fail(ErrorCode::kIo, "mmap of a frame buffer failed: " + std::string(std::strerror(err)));
      }
      mapped_[buffer.get()] = {address, plane.length};
      std::unique_ptr<lc::Request> request = camera_->createRequest(static_cast<std::uint64_t>(requests_.size()));
      if (!request || request->addBuffer(stream_, buffer.get()) != 0) {
        release_buffers();
        return fail(ErrorCode::kRuntime, "cannot create a capture request");
      }
      requests_.push_back(std::move(request));
    }
    camera_->requestCompleted.connect(this, &LibcameraBackend::on_request_completed);
    lc::ControlList start_controls(camera_->controls());
    fill_controls(start_controls);
    const std::int64_t frame_us = std::llround(1e6 / config_.frame_rate_hz);
    const std::array<std::int64_t, 2> durations = {frame_us, frame_us};
    // Controls the camera does not list are refused (and logged) by libcamera: set only its own.
    if (has_control(lc::controls::FrameDurationLimits)) {
      start_controls.set(lc::controls::FrameDurationLimits, lc::Span<const std::int64_t, 2>(durations));
    }
    if (const int r = camera_->start(&start_controls); r != 0) {
      camera_->requestCompleted.disconnect(this);
      release_buffers();
      return fail(ErrorCode::kRuntime, "cannot start the camera: " + std::string(std::strerror(-r)));
    }
    for (std::unique_ptr<lc::Request>& request : requests_) {
      fill_controls(request->controls(), request->cookie());
      if (const int r = camera_->queueRequest(request.get()); r != 0) {
        stop_device();
        return fail(ErrorCode::kRuntime, "cannot queue a request: " + std::string(std::strerror(-r)));
      }
    }
    return {};
  }

  void stop_device() override {
    camera_->stop();  // completes the pending requests as cancelled
    camera_->requestCompleted.disconnect(this);
    {
      std::lock_guard lock(mutex_);
      completed_.clear();
    }
    release_buffers();
  }

  Result<Frame> acquire_frame_device(const std::stop_token& stop) override {
    lc::Request* request = nullptr;
    {
      std::unique_lock lock(mutex_);
      arrived_.wait_for(lock, std::chrono::milliseconds(100),
                        [&] { return !completed_.empty() || disconnected_ || stop.stop_requested(); });
      if (disconnected_) return fail(ErrorCode::kDisconnected, "the camera was disconnected");
      if (stop.stop_requested()) return fail(ErrorCode::kCancelled, "stopped");
      if (completed_.empty()) return fail(ErrorCode::kTimeout, "no frame yet");
      request = completed_.front();
      completed_.pop_front();
    }
    Result<Frame> frame = take(*request);
    // Back to the camera with the controls in force now.
    request->reuse(lc::Request::ReuseBuffers);
    fill_controls(request->controls(), request->cookie());
    if (const int r = camera_->queueRequest(request); r != 0) {
      return fail(ErrorCode::kRuntime, "cannot queue a request: " + std::string(std::strerror(-r)));
    }
    return frame;
  }

  Result<AppliedControl> set_exposure_device(double exposure_us) override {
    if (!exposure_range_) return fail(ErrorCode::kUnsupported, "unsupported control: ExposureTime");
    const auto value = static_cast<std::int32_t>(
        std::clamp<double>(std::lround(exposure_us), exposure_range_->first, exposure_range_->second));
    std::lock_guard lock(mutex_);
    exposure_us_ = value;
    // A sensor integrates whole lines: once a frame has told what it makes of this value,
    // that is what frames taken with it will report.
    auto learned = reported_exposure_.find(value);
    return AppliedControl{learned != reported_exposure_.end() ? learned->second : static_cast<double>(value),
                          std::nullopt};
  }

  Result<AppliedControl> set_gain_device(double gain) override {
    if (!gain_range_) return fail(ErrorCode::kUnsupported, "unsupported control: AnalogueGain");
    const float value = std::clamp(static_cast<float>(gain), gain_range_->first, gain_range_->second);
    std::lock_guard lock(mutex_);
    gain_ = value;
    return AppliedControl{value, std::nullopt};
  }

 private:
  struct Mapping {
    void* address;
    std::size_t length;
  };

  Result<std::unique_ptr<lc::CameraConfiguration>> generate(const StreamConfig& config) const {
    const std::optional<lc::PixelFormat> format = to_libcamera(config.pixel_format);
    if (!format) {
      return fail(ErrorCode::kUnsupported,
                  fmt::format("pixel format {} has no libcamera equivalent", pixel_format_name(config.pixel_format)));
    }
    std::unique_ptr<lc::CameraConfiguration> generated = camera_->generateConfiguration({role_for(config.pixel_format)});
    if (!generated || generated->empty()) return fail(ErrorCode::kUnsupported, "the camera offers no stream");
    lc::StreamConfiguration& s = generated->at(0);
    s.pixelFormat = *format;
    if (config.width > 0) s.size = lc::Size(static_cast<unsigned>(config.width), static_cast<unsigned>(config.height));
    s.bufferCount = static_cast<unsigned>(libcamera_.buffer_count);
    if (generated->validate() == lc::CameraConfiguration::Invalid) {
      return fail(ErrorCode::kUnsupported, "libcamera cannot deliver " + std::string(pixel_format_name(config.pixel_format)));
    }
    if (s.pixelFormat != *format) {
      return fail(ErrorCode::kUnsupported, fmt::format("the camera offers {} instead of {}", s.pixelFormat.toString(),
                                                       pixel_format_name(config.pixel_format)));
    }
    return generated;
  }

  bool has_control(const lc::ControlId& id) const { return camera_->controls().count(&id) > 0; }

  // AeEnable off and the current exposure and gain, for the start or for one request.
  void fill_controls(lc::ControlList& controls, std::optional<std::uint64_t> cookie = std::nullopt) {
    std::lock_guard lock(mutex_);
    if (has_control(lc::controls::AeEnable)) controls.set(lc::controls::AeEnable, false);
    if (exposure_us_ > 0) controls.set(lc::controls::ExposureTime, exposure_us_);
    if (gain_range_) controls.set(lc::controls::AnalogueGain, gain_);
    if (cookie) requested_[*cookie] = exposure_us_;
  }

  void on_request_completed(lc::Request* request) {  // libcamera's thread
    if (request->status() == lc::Request::RequestCancelled) return;
    std::lock_guard lock(mutex_);
    completed_.push_back(request);
    arrived_.notify_all();
  }

  void on_disconnected() {  // libcamera's thread
    std::lock_guard lock(mutex_);
    disconnected_ = true;
    arrived_.notify_all();
  }

  Result<Frame> take(lc::Request& request) {
    lc::FrameBuffer* buffer = request.buffers().begin()->second;
    const lc::FrameMetadata& meta = buffer->metadata();
    if (meta.status != lc::FrameMetadata::FrameSuccess) {
      return fail(ErrorCode::kInvalidFrame, fmt::format("frame {} failed in the camera pipeline", meta.sequence));
    }
    const int type = pixel_format_cv_type(config_.pixel_format);
    const std::size_t row_bytes = static_cast<std::size_t>(config_.width) * CV_ELEM_SIZE(type);
    const std::size_t expected = static_cast<std::size_t>(stride_) * (config_.height - 1) + row_bytes;
    const std::size_t used = meta.planes().empty() ? 0 : meta.planes()[0].bytesused;
    auto mapping = mapped_.find(buffer);
    if (mapping == mapped_.end()) return fail(ErrorCode::kInternal, "a completed request holds an unknown buffer");
    if (used < expected || mapping->second.length < expected) {
      return fail(ErrorCode::kInvalidFrame, fmt::format("short buffer in frame {}: {} of {} bytes", meta.sequence, used, expected));
    }
    Frame frame;
    frame.image = cv::Mat(config_.height, config_.width, type);
    const auto* src = static_cast<const unsigned char*>(mapping->second.address);
    for (int y = 0; y < config_.height; ++y) std::memcpy(frame.image.ptr(y), src + static_cast<std::size_t>(y) * stride_, row_bytes);
    frame.pixel_format = config_.pixel_format;
    frame.width = config_.width;
    frame.height = config_.height;
    frame.sequence = meta.sequence;
    // libcamera stamps the start of exposure on CLOCK_MONOTONIC, std::chrono::steady_clock's.
    frame.timestamp_ns = static_cast<std::int64_t>(meta.timestamp);
    if (std::optional<std::int32_t> exposure = request.metadata().get(lc::controls::ExposureTime)) {
      frame.exposure_us = *exposure;
      std::lock_guard lock(mutex_);
      auto asked = requested_.find(request.cookie());
      // Learnt only from frames whose own request asked for the value now in force, so
      // the metadata describes that value and not one still in the pipeline.
      if (asked != requested_.end() && asked->second == exposure_us_ && last_reported_request_ == exposure_us_) {
        reported_exposure_[exposure_us_] = *exposure;
      }
      if (asked != requested_.end()) last_reported_request_ = asked->second;
    }
    if (std::optional<float> gain = request.metadata().get(lc::controls::AnalogueGain)) frame.gain = *gain;
    return frame;
  }

  void release_buffers() {
    for (auto& [buffer, m] : mapped_) ::munmap(m.address, m.length);
    mapped_.clear();
    requests_.clear();
    if (allocator_ && stream_) allocator_->free(stream_);
    allocator_.reset();
  }

  const LibcameraOptions libcamera_;
  std::shared_ptr<lc::CameraManager> manager_;
  std::shared_ptr<lc::Camera> camera_;
  std::unique_ptr<lc::CameraConfiguration> configuration_;
  lc::Stream* stream_ = nullptr;
  unsigned stride_ = 0;
  StreamConfig config_;
  std::unique_ptr<lc::FrameBufferAllocator> allocator_;
  std::map<const lc::FrameBuffer*, Mapping> mapped_;
  std::vector<std::unique_ptr<lc::Request>> requests_;
  std::optional<std::pair<std::int32_t, std::int32_t>> exposure_range_;
  std::optional<std::pair<float, float>> gain_range_;

  std::mutex mutex_;  // guards the members below; completions arrive on libcamera's thread
  std::condition_variable arrived_;
  std::deque<lc::Request*> completed_;
  bool disconnected_ = false;
  std::int32_t exposure_us_ = 0;
  float gain_ = 1.0f;
  std::map<std::uint64_t, std::int32_t> requested_;         // exposure each request (cookie) asked for
  std::map<std::int32_t, double> reported_exposure_;        // what the sensor makes of a value
  std::int32_t last_reported_request_ = -1;
};

}  // namespace

Problems LibcameraOptions::validate() const {
  Problems p;
  if (buffer_count < 1) p.push_back({"buffer_count", "must be at least 1"});
  return p;
}

Result<std::vector<DeviceInfo>> list_libcamera_devices() {
  std::string error;
  std::shared_ptr<lc::CameraManager> manager = camera_manager(&error);
  if (!manager) return fail(ErrorCode::kRuntime, error);
  std::vector<DeviceInfo> devices;
  for (const std::shared_ptr<lc::Camera>& camera : manager->cameras()) {
    DeviceInfo info;
    info.id = camera->id();
    if (std::optional<std::string> model = camera->properties().get(lc::properties::Model)) info.model = *model;
    if (auto e = control_range<std::int32_t>(*camera, lc::controls::ExposureTime)) {
      info.has_exposure = true;
      info.exposure_min_us = e->first;
      info.exposure_max_us = e->second;
    }
    if (auto g = control_range<float>(*camera, lc::controls::AnalogueGain)) {
      info.has_gain = true;
      info.gain_min = g->first;
      info.gain_max = g->second;
    }
    if (std::unique_ptr<lc::CameraConfiguration> c = camera->generateConfiguration({lc::StreamRole::Raw})) {
      if (!c->empty()) {
        for (const lc::PixelFormat& f : c->at(0).formats().pixelformats()) info.formats.push_back(f.toString());
      }
    }
    devices.push_back(std::move(info));
  }
  return devices;
}

std::unique_ptr<Camera> make_libcamera_camera(const CameraOptions& options, const LibcameraOptions& libcamera) {
  return std::make_unique<Camera>(options, std::make_unique<LibcameraBackend>(libcamera));
}

}  // namespace omnilux
