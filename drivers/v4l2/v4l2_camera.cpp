#include "drivers/v4l2/v4l2_camera.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <deque>
#include <filesystem>
#include <mutex>
#include <optional>

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/mman.h>

#include <fmt/format.h>

#include "core/log.h"
#include "core/strings.h"
#include "drivers/v4l2/v4l2_format.h"

namespace omnilux {
namespace {

// V4L2_CID_EXPOSURE_ABSOLUTE counts in units of 100 µs.
constexpr double kExposureUnitUs = 100.0;

std::int64_t steady_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::string errno_text(int err) { return std::string(std::strerror(err)) + " (" + std::to_string(err) + ")"; }

bool is_unplug(int err) { return err == EIO || err == ENODEV || err == ENXIO; }

struct Control {
  bool present = false;
  std::int32_t minimum = 0, maximum = 0, step = 1, default_value = 0;
};

Control query_control(V4l2DeviceIo& io, int fd, std::uint32_t id) {
  v4l2_queryctrl q{};
  q.id = id;
  Control c;
  if (xioctl(io, fd, VIDIOC_QUERYCTRL, &q) == 0 && !(q.flags & V4L2_CTRL_FLAG_DISABLED)) {
    c.present = true;
    c.minimum = q.minimum;
    c.maximum = q.maximum;
    c.step = q.step > 0 ? q.step : 1;
    c.default_value = q.default_value;
  }
  return c;
}

std::int32_t snap(const Control& c, double value) {
  const double clamped = std::clamp(value, static_cast<double>(c.minimum), static_cast<double>(c.maximum));
  const double steps = std::round((clamped - c.minimum) / c.step);
  return static_cast<std::int32_t>(std::min<double>(c.minimum + steps * c.step, c.maximum));
}

std::string c_string(const unsigned char* s, std::size_t n) {
  return std::string(reinterpret_cast<const char*>(s), strnlen(reinterpret_cast<const char*>(s), n));
}

std::vector<std::uint32_t> enumerate_formats(V4l2DeviceIo& io, int fd) {
  std::vector<std::uint32_t> formats;
  for (std::uint32_t index = 0;; ++index) {
    v4l2_fmtdesc d{};
    d.index = index;
    d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(io, fd, VIDIOC_ENUM_FMT, &d) != 0) break;
    formats.push_back(d.pixelformat);
  }
  return formats;
}

// Gain is linear relative to the control's default (most UVC and sensor drivers default
// to unity gain); a control whose default is not positive cannot be scaled.
bool gain_scalable(const Control& c) { return c.present && c.default_value > 0; }

Result<DeviceInfo> describe_device(V4l2DeviceIo& io, int fd, const std::string& path) {
  v4l2_capability cap{};
  if (xioctl(io, fd, VIDIOC_QUERYCAP, &cap) != 0) {
    return fail(ErrorCode::kIo, path + ": VIDIOC_QUERYCAP failed: " + errno_text(errno));
  }
  const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    return fail(ErrorCode::kUnsupported, path + " is not a video capture device");
  }
  if (!(caps & V4L2_CAP_STREAMING)) {
    return fail(ErrorCode::kUnsupported, path + " does not support streaming I/O");
  }
  DeviceInfo info;
  info.id = path;
  info.model = c_string(cap.card, sizeof cap.card);
  info.driver = c_string(cap.driver, sizeof cap.driver);
  info.bus = c_string(cap.bus_info, sizeof cap.bus_info);
  for (std::uint32_t f : enumerate_formats(io, fd)) info.formats.push_back(fourcc_name(f));
  const Control exposure = query_control(io, fd, V4L2_CID_EXPOSURE_ABSOLUTE);
  if (exposure.present) {
    info.has_exposure = true;
    info.exposure_min_us = exposure.minimum * kExposureUnitUs;
    info.exposure_max_us = exposure.maximum * kExposureUnitUs;
  }
  const Control gain = query_control(io, fd, V4L2_CID_GAIN);
  if (gain_scalable(gain)) {
    info.has_gain = true;
    info.gain_min = static_cast<double>(gain.minimum) / gain.default_value;
    info.gain_max = static_cast<double>(gain.maximum) / gain.default_value;
  }
  return info;
}

std::vector<std::string> video_nodes() {
  std::vector<std::string> nodes;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator("/dev", ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("video", 0) == 0 && name.size() > 5 &&
        std::all_of(name.begin() + 5, name.end(), [](unsigned char c) { return std::isdigit(c); })) {
      nodes.push_back(entry.path().string());
    }
  }
  std::sort(nodes.begin(), nodes.end(), [](const std::string& a, const std::string& b) {
    return a.size() != b.size() ? a.size() < b.size() : a < b;
  });
  return nodes;
}

class V4l2Backend final : public CameraBackend {
 public:
  V4l2Backend(V4l2Options v4l2, std::shared_ptr<V4l2DeviceIo> io) : v4l2_(v4l2), io_(std::move(io)) {}

 protected:
  Status open_device() override {
    std::vector<std::string> candidates;
    if (!options().device.empty()) candidates.push_back(options().device);
    else candidates = video_nodes();
    if (candidates.empty()) return fail(ErrorCode::kNotFound, "no V4L2 device under /dev/video*");
    std::string reasons;
    for (const std::string& path : candidates) {
      const int fd = io_->open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
      if (fd < 0) {
        const int err = errno;
        if (!options().device.empty()) {
          return fail(err == ENOENT ? ErrorCode::kNotFound : ErrorCode::kIo,
                      "cannot open " + path + ": " + errno_text(err) +
                          (err == EACCES ? "; is the user in the 'video' group?" : ""));
        }
        reasons += " " + path + ": " + errno_text(err) + ";";
        continue;
      }
      Result<DeviceInfo> info = describe_device(*io_, fd, path);
      if (!info.ok()) {
        io_->close(fd);
        if (!options().device.empty()) return info.error();
        reasons += " " + info.error().message + ";";
        continue;
      }
      fd_ = fd;
      path_ = path;
      info_ = std::move(info).value();
      formats_ = enumerate_formats(*io_, fd_);
      exposure_ = query_control(*io_, fd_, V4L2_CID_EXPOSURE_ABSOLUTE);
      exposure_auto_ = query_control(*io_, fd_, V4L2_CID_EXPOSURE_AUTO);
      exposure_priority_ = query_control(*io_, fd_, V4L2_CID_EXPOSURE_AUTO_PRIORITY);
      gain_ = query_control(*io_, fd_, V4L2_CID_GAIN);
      return {};
    }
    if (!reasons.empty()) reasons.pop_back();
    return fail(ErrorCode::kNotFound, "no usable V4L2 capture device:" + reasons);
  }

  void close_device() override {
    if (fd_ >= 0) io_->close(fd_);
    fd_ = -1;
  }

  std::string device_description() const override {
    if (path_.empty()) return options().device.empty() ? "v4l2, first device found" : "v4l2 " + options().device;
    return "v4l2 " + path_ + (info_.model.empty() ? "" : " '" + info_.model + "'");
  }

  CameraCapabilities query_capabilities() const override {
    CameraCapabilities c;
    c.exposure_metadata = true;  // tagged here from the timestamps, see the header
    c.exposure_latency_frames = 0;
    c.gain_control = gain_scalable(gain_);
    if (exposure_.present && exposure_.maximum > 0) {
      c.min_exposure_us = std::max<std::int32_t>(exposure_.minimum, 1) * kExposureUnitUs;
      c.max_exposure_us = exposure_.maximum * kExposureUnitUs;
    }
    return c;
  }

  Status validate_device(StreamConfig& config) const override {
    std::optional<std::uint32_t> fourcc;
    for (std::uint32_t candidate : v4l2_candidates(config.pixel_format)) {
      if (std::find(formats_.begin(), formats_.end(), candidate) != formats_.end()) {
        fourcc = candidate;
        break;
      }
    }
    if (!fourcc) {
      std::vector<std::string> names;
      for (std::uint32_t f : formats_) names.push_back(fourcc_name(f));
      return fail(ErrorCode::kUnsupported, fmt::format("no device format delivers {} (the device offers {})",
                                                       pixel_format_name(config.pixel_format),
                                                       names.empty() ? "none" : join(names, ", ")));
    }
    v4l2_format f{};
    f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (config.width == 0) {
      if (xioctl(*io_, fd_, VIDIOC_G_FMT, &f) != 0) return ioctl_failure("VIDIOC_G_FMT");
    } else {
      f.fmt.pix.width = static_cast<std::uint32_t>(config.width);
      f.fmt.pix.height = static_cast<std::uint32_t>(config.height);
    }
    f.fmt.pix.pixelformat = *fourcc;
    f.fmt.pix.field = V4L2_FIELD_NONE;
    if (xioctl(*io_, fd_, VIDIOC_TRY_FMT, &f) != 0 && errno != ENOTTY) return ioctl_failure("VIDIOC_TRY_FMT");
    if (!v4l2_can_deliver(f.fmt.pix.pixelformat, config.pixel_format)) {
      return fail(ErrorCode::kUnsupported, fmt::format("the device answers {} for {}, which cannot give {}",
                                                       fourcc_name(f.fmt.pix.pixelformat), fourcc_name(*fourcc),
                                                       pixel_format_name(config.pixel_format)));
    }
    config.width = static_cast<int>(f.fmt.pix.width);
    config.height = static_cast<int>(f.fmt.pix.height);

    if (config.exposure_us > 0) {
      if (!exposure_.present) return fail(ErrorCode::kUnsupported, "unsupported control: exposure (V4L2_CID_EXPOSURE_ABSOLUTE)");
      config.exposure_us = snap(exposure_, config.exposure_us / kExposureUnitUs) * kExposureUnitUs;
    }
    if (gain_scalable(gain_)) {
      config.gain = static_cast<double>(snap(gain_, config.gain * gain_.default_value)) / gain_.default_value;
    } else if (config.gain != 1.0) {
      return fail(ErrorCode::kUnsupported, "unsupported control: gain (no V4L2_CID_GAIN with a positive default)");
    }
    return {};
  }

  Status configure_device(const StreamConfig& config) override {
    std::uint32_t fourcc = 0;
    for (std::uint32_t candidate : v4l2_candidates(config.pixel_format)) {
      if (std::find(formats_.begin(), formats_.end(), candidate) != formats_.end()) {
        fourcc = candidate;
        break;
      }
    }
    v4l2_format f{};
    f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    f.fmt.pix.width = static_cast<std::uint32_t>(config.width);
    f.fmt.pix.height = static_cast<std::uint32_t>(config.height);
    f.fmt.pix.pixelformat = fourcc;
    f.fmt.pix.field = V4L2_FIELD_NONE;
    if (xioctl(*io_, fd_, VIDIOC_S_FMT, &f) != 0) return ioctl_failure("VIDIOC_S_FMT");
    if (static_cast<int>(f.fmt.pix.width) != config.width || static_cast<int>(f.fmt.pix.height) != config.height ||
        !v4l2_can_deliver(f.fmt.pix.pixelformat, config.pixel_format)) {
      return fail(ErrorCode::kUnsupported,
                  fmt::format("the device set {} {}x{} where {} {}x{} was negotiated", fourcc_name(f.fmt.pix.pixelformat),
                              f.fmt.pix.width, f.fmt.pix.height, fourcc_name(fourcc), config.width, config.height));
    }
    layout_.fourcc = f.fmt.pix.pixelformat;
    layout_.width = static_cast<int>(f.fmt.pix.width);
    layout_.height = static_cast<int>(f.fmt.pix.height);
    layout_.bytes_per_line = f.fmt.pix.bytesperline;
    layout_.size_image = f.fmt.pix.sizeimage;
    if (layout_.fourcc != V4L2_PIX_FMT_MJPEG && layout_.bytes_per_line == 0) {
      PixelFormat native;
      if (v4l2_native_format(layout_.fourcc, &native)) {
        layout_.bytes_per_line = static_cast<std::size_t>(layout_.width) * CV_ELEM_SIZE(pixel_format_cv_type(native));
      }
    }
    pixel_format_ = config.pixel_format;

    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(*io_, fd_, VIDIOC_G_PARM, &parm) == 0 && (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
      parm.parm.capture.timeperframe.numerator = 1000;
      parm.parm.capture.timeperframe.denominator = static_cast<std::uint32_t>(std::lround(config.frame_rate_hz * 1000));
      if (xioctl(*io_, fd_, VIDIOC_S_PARM, &parm) != 0) return ioctl_failure("VIDIOC_S_PARM");
      const auto& t = parm.parm.capture.timeperframe;
      if (t.numerator > 0) {
        const double rate = static_cast<double>(t.denominator) / t.numerator;
        if (std::abs(rate - config.frame_rate_hz) > 1e-3 * config.frame_rate_hz) {
          module_logger("drivers")->info("{}: frame rate {} Hz set as {} Hz", describe(), config.frame_rate_hz, rate);
        }
      }
    }

    if (config.exposure_us > 0) {
      Result<AppliedControl> applied = set_exposure_device(config.exposure_us);
      if (!applied.ok()) return applied.error();
    }
    if (gain_scalable(gain_)) {
      Result<AppliedControl> applied = set_gain_device(config.gain);
      if (!applied.ok()) return applied.error();
    }
    return {};
  }

  Status start_device() override {
    v4l2_requestbuffers req{};
    req.count = static_cast<std::uint32_t>(v4l2_.buffer_count);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (xioctl(*io_, fd_, VIDIOC_REQBUFS, &req) != 0) return ioctl_failure("VIDIOC_REQBUFS");
    if (req.count < 2) {
      release_buffers();
      return fail(ErrorCode::kRuntime, fmt::format("the device granted {} buffer(s); streaming needs 2", req.count));
    }
    for (std::uint32_t i = 0; i < req.count; ++i) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      b.index = i;
      if (xioctl(*io_, fd_, VIDIOC_QUERYBUF, &b) != 0) {
        Failure f = ioctl_failure("VIDIOC_QUERYBUF");
        release_buffers();
        return f;
      }
      void* p = io_->mmap(b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, static_cast<off_t>(b.m.offset));
      if (p == MAP_FAILED) {
        Failure f = fail(ErrorCode::kIo, "mmap of buffer " + std::to_string(i) + " failed: " + errno_text(errno));
        release_buffers();
        return f;
      }
      buffers_.push_back({p, b.length});
    }
    for (std::uint32_t i = 0; i < buffers_.size(); ++i) {
      if (Status s = queue_buffer(i); !s) {
        release_buffers();
        return s;
      }
    }
    {
      // What was set before streaming is in effect from the first frame on.
      std::lock_guard lock(tags_mutex_);
      if (!changes_.empty()) settled_exposure_us_ = changes_.back().exposure_us;
      changes_.clear();
    }
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(*io_, fd_, VIDIOC_STREAMON, &type) != 0) {
      Failure f = ioctl_failure("VIDIOC_STREAMON");
      release_buffers();
      return f;
    }
    return {};
  }

  void stop_device() override {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    xioctl(*io_, fd_, VIDIOC_STREAMOFF, &type);
    release_buffers();
  }

  Result<Frame> acquire_frame_device(const std::stop_token& stop) override {
    while (!stop.stop_requested()) {
      short revents = 0;
      const int n = io_->poll(fd_, POLLIN, &revents, v4l2_.poll_slice_ms);
      if (n < 0) {
        if (errno == EINTR) continue;
        return fail(ErrorCode::kIo, "poll failed: " + errno_text(errno));
      }
      if (n == 0) return fail(ErrorCode::kTimeout, "no frame yet");
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      if (xioctl(*io_, fd_, VIDIOC_DQBUF, &b) != 0) {
        const int err = errno;
        if (err == EAGAIN) continue;  // woken without a frame: poll again
        if (is_unplug(err)) return fail(ErrorCode::kDisconnected, "device unplugged: VIDIOC_DQBUF: " + errno_text(err));
        return fail(ErrorCode::kIo, "VIDIOC_DQBUF failed: " + errno_text(err));
      }
      return take_buffer(b);
    }
    return fail(ErrorCode::kCancelled, "stopped");
  }

  Result<AppliedControl> set_exposure_device(double exposure_us) override {
    if (!exposure_.present) {
      return fail(ErrorCode::kUnsupported, "unsupported control: exposure (V4L2_CID_EXPOSURE_ABSOLUTE)");
    }
    if (!manual_exposure_) {
      if (exposure_auto_.present) {
        if (Status s = set_control(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, "exposure_auto"); !s) return s.error();
      }
      // Keep the frame rate constant: UVC cameras otherwise stretch frames to fit.
      if (exposure_priority_.present) {
        if (Status s = set_control(V4L2_CID_EXPOSURE_AUTO_PRIORITY, 0, "exposure_auto_priority"); !s) {
          module_logger("drivers")->warn("{}: {}", describe(), s.error().message);
        }
      }
      manual_exposure_ = true;
    }
    const std::int32_t value = snap(exposure_, exposure_us / kExposureUnitUs);
    if (Status s = set_control(V4L2_CID_EXPOSURE_ABSOLUTE, value, "exposure"); !s) return s.error();
    Result<std::int32_t> read = get_control(V4L2_CID_EXPOSURE_ABSOLUTE, "exposure");
    if (!read.ok()) return read.error();
    if (*read != value) {
      return fail(ErrorCode::kRuntime, fmt::format("exposure not applied: set {} us, the device reports {} us",
                                                   value * kExposureUnitUs, *read * kExposureUnitUs));
    }
    const double applied = *read * kExposureUnitUs;
    std::lock_guard lock(tags_mutex_);
    changes_.push_back({steady_now_ns(), applied, std::nullopt});
    return AppliedControl{applied, std::nullopt};
  }

  Result<AppliedControl> set_gain_device(double gain) override {
    if (!gain_scalable(gain_)) return fail(ErrorCode::kUnsupported, "unsupported control: gain");
    const std::int32_t value = snap(gain_, gain * gain_.default_value);
    if (Status s = set_control(V4L2_CID_GAIN, value, "gain"); !s) return s.error();
    Result<std::int32_t> read = get_control(V4L2_CID_GAIN, "gain");
    if (!read.ok()) return read.error();
    if (*read != value) {
      return fail(ErrorCode::kRuntime, fmt::format("gain not applied: set {}, the device reports {}", value, *read));
    }
    std::lock_guard lock(tags_mutex_);
    gain_applied_ = static_cast<double>(*read) / gain_.default_value;
    return AppliedControl{gain_applied_, std::nullopt};
  }

 private:
  struct MappedBuffer {
    void* address;
    std::size_t length;
  };
  // An exposure change, waiting to take effect: the frame in progress when it was set (the
  // first to end after it), then `exposure_latency_frames` more, still carry the old value.
  struct PendingChange {
    std::int64_t set_ns;
    double exposure_us;
    std::optional<std::uint64_t> first_sequence;
  };

  Failure ioctl_failure(const char* name) const {
    const int err = errno;
    if (is_unplug(err)) return fail(ErrorCode::kDisconnected, std::string("device unplugged: ") + name + ": " + errno_text(err));
    return fail(ErrorCode::kIo, std::string(name) + " failed: " + errno_text(err));
  }

  Status set_control(std::uint32_t id, std::int32_t value, const char* what) {
    v4l2_control c{};
    c.id = id;
    c.value = value;
    if (xioctl(*io_, fd_, VIDIOC_S_CTRL, &c) != 0) {
      const int err = errno;
      if (is_unplug(err)) return fail(ErrorCode::kDisconnected, fmt::format("device unplugged while setting {}", what));
      return fail(ErrorCode::kIo, fmt::format("setting {} to {} failed: {}", what, value, errno_text(err)));
    }
    return {};
  }

  Result<std::int32_t> get_control(std::uint32_t id, const char* what) {
    v4l2_control c{};
    c.id = id;
    if (xioctl(*io_, fd_, VIDIOC_G_CTRL, &c) != 0) {
      const int err = errno;
      if (is_unplug(err)) return fail(ErrorCode::kDisconnected, fmt::format("device unplugged while reading {}", what));
      return fail(ErrorCode::kIo, fmt::format("reading {} failed: {}", what, errno_text(err)));
    }
    return c.value;
  }

  Status queue_buffer(std::uint32_t index) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = index;
    if (xioctl(*io_, fd_, VIDIOC_QBUF, &b) != 0) return ioctl_failure("VIDIOC_QBUF");
    return {};
  }

  void release_buffers() {
    for (const MappedBuffer& m : buffers_) io_->munmap(m.address, m.length);
    buffers_.clear();
    v4l2_requestbuffers req{};
    req.count = 0;
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    xioctl(*io_, fd_, VIDIOC_REQBUFS, &req);
  }

  // The exposure a frame carries, from the pending changes (acquisition thread).
  double tag_exposure(std::uint64_t sequence, std::int64_t end_ns) {
    std::lock_guard lock(tags_mutex_);
    while (!changes_.empty()) {
      PendingChange& change = changes_.front();
      if (!change.first_sequence) {
        if (end_ns <= change.set_ns) break;  // exposed before the change
        change.first_sequence = sequence;
      }
      // The first frame to end after the change was already exposing when it came.
      if (sequence < *change.first_sequence + 1 + static_cast<std::uint64_t>(v4l2_.exposure_latency_frames)) break;
      settled_exposure_us_ = change.exposure_us;
      changes_.pop_front();
    }
    return settled_exposure_us_;
  }

  Result<Frame> take_buffer(const v4l2_buffer& b) {
    const std::int64_t arrived_ns = steady_now_ns();
    if (b.index >= buffers_.size()) {
      return fail(ErrorCode::kInternal, fmt::format("the device returned buffer {} of {}", b.index, buffers_.size()));
    }
    const bool monotonic = (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
    // Without a monotonic device timestamp the arrival time stands in: it is later than
    // the frame's end, so a change can only look earlier to it by the queue's delay.
    const std::int64_t end_ns = monotonic ? static_cast<std::int64_t>(b.timestamp.tv_sec) * 1000000000 +
                                                static_cast<std::int64_t>(b.timestamp.tv_usec) * 1000
                                          : arrived_ns;
    const double exposure_us = tag_exposure(b.sequence, end_ns);
    Result<cv::Mat> image = [&]() -> Result<cv::Mat> {
      if (b.flags & V4L2_BUF_FLAG_ERROR) {
        return fail(ErrorCode::kInvalidFrame, fmt::format("corrupt frame {}: the driver flagged it (V4L2_BUF_FLAG_ERROR)", b.sequence));
      }
      if (b.bytesused > buffers_[b.index].length) {
        return fail(ErrorCode::kInvalidFrame, fmt::format("corrupt frame {}: {} bytes used in a buffer of {}", b.sequence,
                                                          b.bytesused, buffers_[b.index].length));
      }
      return v4l2_convert(layout_, buffers_[b.index].address, b.bytesused, pixel_format_);
    }();
    // The buffer goes back to the device whatever its content.
    Status requeued = queue_buffer(b.index);
    if (!image.ok()) {
      Failure f = image.error();
      if (f.code == ErrorCode::kInvalidFrame && f.message.find("frame") == std::string::npos) {
        f.message = fmt::format("frame {}: {}", b.sequence, f.message);
      }
      return f;
    }
    if (!requeued.ok() && requeued.error().code == ErrorCode::kDisconnected) return requeued.error();
    Frame frame;
    frame.image = std::move(image).value();
    frame.pixel_format = pixel_format_;
    frame.width = frame.image.cols;
    frame.height = frame.image.rows;
    frame.sequence = b.sequence;
    frame.timestamp_ns = end_ns;
    frame.exposure_us = exposure_us;
    {
      std::lock_guard lock(tags_mutex_);
      frame.gain = gain_applied_;
    }
    return frame;
  }

  const V4l2Options v4l2_;
  std::shared_ptr<V4l2DeviceIo> io_;
  int fd_ = -1;
  std::string path_;
  DeviceInfo info_;
  std::vector<std::uint32_t> formats_;
  Control exposure_, exposure_auto_, exposure_priority_, gain_;
  bool manual_exposure_ = false;
  V4l2Layout layout_;
  PixelFormat pixel_format_ = PixelFormat::kRgb8;
  std::vector<MappedBuffer> buffers_;

  std::mutex tags_mutex_;
  std::deque<PendingChange> changes_;  // guarded by tags_mutex_
  double settled_exposure_us_ = 0;     // guarded by tags_mutex_; 0 until set
  double gain_applied_ = 0;            // guarded by tags_mutex_
};

}  // namespace

Problems V4l2Options::validate() const {
  Problems problems;
  if (buffer_count < 2) problems.push_back({"buffer_count", "must be at least 2"});
  if (exposure_latency_frames < 0) problems.push_back({"exposure_latency_frames", "must not be negative"});
  if (poll_slice_ms <= 0) problems.push_back({"poll_slice_ms", "must be positive"});
  return problems;
}

Result<DeviceInfo> query_v4l2_device(V4l2DeviceIo& io, const std::string& path) {
  const int fd = io.open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return fail(ErrorCode::kIo, "cannot open " + path + ": " + errno_text(errno));
  Result<DeviceInfo> info = describe_device(io, fd, path);
  io.close(fd);
  return info;
}

std::vector<DeviceInfo> list_v4l2_devices(V4l2DeviceIo& io) {
  std::vector<DeviceInfo> devices;
  for (const std::string& path : video_nodes()) {
    Result<DeviceInfo> info = query_v4l2_device(io, path);
    if (info.ok()) devices.push_back(std::move(info).value());
  }
  return devices;
}

std::unique_ptr<Camera> make_v4l2_camera(const CameraOptions& options, const V4l2Options& v4l2,
                                         std::shared_ptr<V4l2DeviceIo> io) {
  return std::make_unique<Camera>(options, std::make_unique<V4l2Backend>(v4l2, std::move(io)));
}

}  // namespace omnilux
