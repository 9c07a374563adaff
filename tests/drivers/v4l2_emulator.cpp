#include "tests/drivers/v4l2_emulator.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>

#include <linux/videodev2.h>
#include <poll.h>
#include <sys/mman.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace omnilux::testing {
namespace {

// mmap offsets of the buffers, as a driver hands them out in QUERYBUF.
constexpr std::uint32_t kOffsetStride = 1u << 24;

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

int set_errno(int err) {
  errno = err;
  return -1;
}

std::size_t bytes_per_pixel(std::uint32_t fourcc) {
  switch (fourcc) {
    case V4L2_PIX_FMT_YUYV: return 2;
    case V4L2_PIX_FMT_RGB24:
    case V4L2_PIX_FMT_BGR24: return 3;
    case V4L2_PIX_FMT_Y16:
    case V4L2_PIX_FMT_SRGGB16: return 2;
    default: return 1;
  }
}

}  // namespace

EmulatedV4l2Device::EmulatedV4l2Device(EmulatedV4l2Config config) : config_(std::move(config)) {
  if (config_.formats.empty()) {
    config_.formats = {V4L2_PIX_FMT_YUYV,  V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_GREY,
                       V4L2_PIX_FMT_RGB24, V4L2_PIX_FMT_BGR24, V4L2_PIX_FMT_SRGGB8};
  }
  fourcc_ = config_.formats.front();
  width_ = config_.sizes.front().first;
  height_ = config_.sizes.front().second;
  bytes_per_line_ = width_ * bytes_per_pixel(fourcc_);
  size_image_ = bytes_per_line_ * height_;
  exposure_value_ = config_.exposure_default;
  gain_value_ = config_.gain_default;
}

EmulatedV4l2Device::~EmulatedV4l2Device() = default;

double EmulatedV4l2Device::scene(int x, int y) const {
  // A smooth gradient with a bright disc: values in [0.5, 8].
  const double gx = static_cast<double>(x) / std::max(width_ - 1, 1);
  const double gy = static_cast<double>(y) / std::max(height_ - 1, 1);
  const double dx = gx - 0.7, dy = gy - 0.3;
  const double disc = dx * dx + dy * dy < 0.01 ? 6.0 : 0.0;
  return 0.5 + 1.5 * gx + 0.5 * gy + disc;
}

int EmulatedV4l2Device::open(const char* path, int) {
  std::lock_guard lock(mutex_);
  if (config_.path != path) return set_errno(ENOENT);
  if (unplugged_) return set_errno(ENODEV);
  const int fd = next_fd_++;
  open_fds_.insert(fd);
  return fd;
}

int EmulatedV4l2Device::close(int fd) {
  std::lock_guard lock(mutex_);
  if (!open_fds_.erase(fd)) return set_errno(EBADF);
  if (open_fds_.empty()) {
    streaming_ = false;
    buffers_.clear();
    done_order_.clear();
  }
  return 0;
}

void* EmulatedV4l2Device::mmap(std::size_t length, int, int, int fd, off_t offset) {
  std::lock_guard lock(mutex_);
  if (!open_fds_.count(fd)) {
    errno = EBADF;
    return MAP_FAILED;
  }
  if (unplugged_) {
    errno = ENODEV;
    return MAP_FAILED;
  }
  const std::size_t index = static_cast<std::size_t>(offset) / kOffsetStride;
  if (offset % kOffsetStride != 0 || index >= buffers_.size() || length > buffers_[index].data.size()) {
    errno = EINVAL;
    return MAP_FAILED;
  }
  void* address = buffers_[index].data.data();
  mapped_.insert(address);
  return address;
}

int EmulatedV4l2Device::munmap(void* address, std::size_t) {
  std::lock_guard lock(mutex_);
  if (!mapped_.erase(address)) return set_errno(EINVAL);
  return 0;
}

int EmulatedV4l2Device::poll(int fd, short events, short* revents, int timeout_ms) {
  std::unique_lock lock(mutex_);
  *revents = 0;
  if (!open_fds_.count(fd)) {
    *revents = POLLNVAL;
    return 1;
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    if (unplugged_) {
      *revents = POLLERR | POLLHUP;
      return 1;
    }
    if (streaming_ && !stalled_) catch_up_locked(now_ns());
    if (spurious_ > 0 || !done_order_.empty()) {
      *revents = static_cast<short>(events & (POLLIN | POLLRDNORM));
      return 1;
    }
    if (!streaming_) {
      *revents = POLLERR;  // as videobuf2 does for a queue that is not streaming
      return 1;
    }
    auto wake = deadline;
    if (!stalled_) {
      const std::int64_t next_ns = stream_start_ns_ + static_cast<std::int64_t>(
                                                          std::llround(next_capture_ * config_.frame_period_s * 1e9));
      const auto next = std::chrono::steady_clock::time_point(std::chrono::nanoseconds(next_ns));
      wake = std::min(wake, next);
    }
    if (std::chrono::steady_clock::now() >= deadline) return 0;
    changed_.wait_until(lock, wake);
  }
}

void EmulatedV4l2Device::catch_up_locked(std::int64_t now) {
  for (;;) {
    const std::int64_t slot_ns =
        stream_start_ns_ + static_cast<std::int64_t>(std::llround(next_capture_ * config_.frame_period_s * 1e9));
    if (slot_ns > now) return;
    const std::uint64_t sequence = next_capture_++;
    auto it = std::find_if(buffers_.begin(), buffers_.end(), [](const Buffer& b) { return b.queued && !b.done; });
    if (it == buffers_.end()) continue;  // no buffer queued: the frame is dropped
    capture_locked(*it, sequence, slot_ns + static_cast<std::int64_t>(config_.frame_period_s * 1e9));
    done_order_.push_back(static_cast<std::uint32_t>(it - buffers_.begin()));
  }
}

int EmulatedV4l2Device::exposure_for_capture_locked(std::uint64_t sequence) const {
  int value = config_.exposure_default;
  for (const ExposureChange& c : exposure_changes_) {
    if (c.first_capture <= sequence) value = c.value;
  }
  return value;
}

double EmulatedV4l2Device::applied_exposure_us(std::uint64_t sequence) const {
  std::lock_guard lock(mutex_);
  return exposure_for_capture_locked(sequence) * 100.0;
}

cv::Mat EmulatedV4l2Device::render_bgr_locked(std::uint64_t sequence) const {
  const double exposure_us = exposure_for_capture_locked(sequence) * 100.0;
  int gain = config_.gain_default;
  for (const auto& [first, value] : gain_by_capture_) {
    if (first <= sequence) gain = value;
  }
  const double scale = exposure_us / 1000.0 * gain / config_.gain_default;
  cv::Mat bgr(height_, width_, CV_8UC3);
  for (int y = 0; y < height_; ++y) {
    for (int x = 0; x < width_; ++x) {
      const double v = std::min(255.0, std::round(scene(x, y) * scale));
      // Channels differ so that an RGB/BGR swap shows: B = v/4, G = v/2, R = v.
      bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<unsigned char>(v / 4), static_cast<unsigned char>(v / 2),
                                          static_cast<unsigned char>(v));
    }
  }
  return bgr;
}

void EmulatedV4l2Device::capture_locked(Buffer& buffer, std::uint64_t sequence, std::int64_t timestamp_ns) {
  const cv::Mat bgr = render_bgr_locked(sequence);
  std::fill(buffer.data.begin(), buffer.data.end(), 0);
  std::size_t used = size_image_;
  switch (fourcc_) {
    case V4L2_PIX_FMT_MJPEG: {
      std::vector<unsigned char> jpeg;
      cv::imencode(".jpg", bgr, jpeg, {cv::IMWRITE_JPEG_QUALITY, 98});
      used = std::min(jpeg.size(), buffer.data.size());
      std::memcpy(buffer.data.data(), jpeg.data(), used);
      break;
    }
    default:
      for (int y = 0; y < height_; ++y) {
        unsigned char* row = buffer.data.data() + y * bytes_per_line_;
        for (int x = 0; x < width_; ++x) {
          const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
          switch (fourcc_) {
            case V4L2_PIX_FMT_YUYV: {
              row[2 * x] = p[2];                  // Y: the red channel stands for luma
              row[2 * x + 1] = 128;               // U or V: grey
              break;
            }
            case V4L2_PIX_FMT_RGB24:
              row[3 * x] = p[2], row[3 * x + 1] = p[1], row[3 * x + 2] = p[0];
              break;
            case V4L2_PIX_FMT_BGR24:
              row[3 * x] = p[0], row[3 * x + 1] = p[1], row[3 * x + 2] = p[2];
              break;
            default:  // GREY and 8-bit Bayer: one sample
              row[x] = p[2];
          }
        }
      }
  }
  buffer.bytesused = static_cast<std::uint32_t>(used);
  buffer.flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_EOF;
  if (short_frames_.count(sequence)) buffer.bytesused = static_cast<std::uint32_t>(used / 2);
  if (error_frames_.count(sequence)) buffer.flags |= V4L2_BUF_FLAG_ERROR;
  buffer.sequence = static_cast<std::uint32_t>(sequence);
  buffer.timestamp_ns = timestamp_ns;
  buffer.done = true;
}

void EmulatedV4l2Device::adjust_format(void* arg) const {
  auto* f = static_cast<v4l2_format*>(arg);
  v4l2_pix_format& pix = f->fmt.pix;
  if (std::find(config_.formats.begin(), config_.formats.end(), pix.pixelformat) == config_.formats.end()) {
    pix.pixelformat = config_.formats.front();
  }
  // The nearest supported size (by area difference), as drivers pick.
  auto best = config_.sizes.front();
  long best_diff = -1;
  for (const auto& s : config_.sizes) {
    const long diff = std::labs(static_cast<long>(s.first) * s.second - static_cast<long>(pix.width) * pix.height) +
                      std::labs(static_cast<long>(s.first) - static_cast<long>(pix.width));
    if (best_diff < 0 || diff < best_diff) best = s, best_diff = diff;
  }
  pix.width = static_cast<std::uint32_t>(best.first);
  pix.height = static_cast<std::uint32_t>(best.second);
  pix.field = V4L2_FIELD_NONE;
  if (pix.pixelformat == V4L2_PIX_FMT_MJPEG) {
    pix.bytesperline = 0;
    pix.sizeimage = pix.width * pix.height * 3;  // generous bound of a JPEG
  } else {
    const std::size_t row = pix.width * bytes_per_pixel(pix.pixelformat);
    const std::size_t a = config_.stride_alignment;
    pix.bytesperline = static_cast<std::uint32_t>((row + a - 1) / a * a);
    pix.sizeimage = pix.bytesperline * pix.height;
  }
  pix.colorspace = V4L2_COLORSPACE_SRGB;
}

int EmulatedV4l2Device::ioctl(int fd, unsigned long request, void* arg) {
  std::lock_guard lock(mutex_);
  if (!open_fds_.count(fd)) return set_errno(EBADF);
  if (unplugged_) return set_errno(request == VIDIOC_DQBUF ? EIO : ENODEV);
  // The sensor runs in real time: whatever it captured by now happened before this call.
  if (streaming_ && !stalled_) catch_up_locked(now_ns());
  const int r = ioctl_locked(request, arg);
  changed_.notify_all();
  return r;
}

int EmulatedV4l2Device::ioctl_locked(unsigned long request, void* arg) {
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* cap = static_cast<v4l2_capability*>(arg);
      std::memset(cap, 0, sizeof *cap);
      std::strncpy(reinterpret_cast<char*>(cap->driver), "emulated", sizeof cap->driver - 1);
      std::strncpy(reinterpret_cast<char*>(cap->card), config_.card.c_str(), sizeof cap->card - 1);
      std::strncpy(reinterpret_cast<char*>(cap->bus_info), "emulated:0", sizeof cap->bus_info - 1);
      cap->version = 0x060100;
      cap->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      cap->capabilities = cap->device_caps | V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* d = static_cast<v4l2_fmtdesc*>(arg);
      if (d->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || d->index >= config_.formats.size()) return set_errno(EINVAL);
      d->pixelformat = config_.formats[d->index];
      d->flags = d->pixelformat == V4L2_PIX_FMT_MJPEG ? V4L2_FMT_FLAG_COMPRESSED : 0;
      return 0;
    }
    case VIDIOC_G_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return set_errno(EINVAL);
      std::memset(&f->fmt, 0, sizeof f->fmt);
      f->fmt.pix.width = static_cast<std::uint32_t>(width_);
      f->fmt.pix.height = static_cast<std::uint32_t>(height_);
      f->fmt.pix.pixelformat = fourcc_;
      f->fmt.pix.bytesperline = static_cast<std::uint32_t>(bytes_per_line_);
      f->fmt.pix.sizeimage = static_cast<std::uint32_t>(size_image_);
      f->fmt.pix.field = V4L2_FIELD_NONE;
      return 0;
    }
    case VIDIOC_TRY_FMT:
    case VIDIOC_S_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (request == VIDIOC_TRY_FMT && !config_.implements_try_fmt) return set_errno(ENOTTY);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return set_errno(EINVAL);
      if (request == VIDIOC_S_FMT && !buffers_.empty()) return set_errno(EBUSY);
      adjust_format(f);
      if (request == VIDIOC_S_FMT) {
        fourcc_ = f->fmt.pix.pixelformat;
        width_ = static_cast<int>(f->fmt.pix.width);
        height_ = static_cast<int>(f->fmt.pix.height);
        bytes_per_line_ = f->fmt.pix.bytesperline;
        size_image_ = f->fmt.pix.sizeimage;
      }
      return 0;
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
      auto* p = static_cast<v4l2_streamparm*>(arg);
      if (p->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return set_errno(EINVAL);
      p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      // The emulated sensor runs at its own period whatever is asked, as fixed-rate
      // capture cards do, and says so.
      p->parm.capture.timeperframe.numerator = static_cast<std::uint32_t>(std::lround(config_.frame_period_s * 1e6));
      p->parm.capture.timeperframe.denominator = 1000000;
      return 0;
    }
    case VIDIOC_QUERYCTRL: {
      auto* q = static_cast<v4l2_queryctrl*>(arg);
      const std::uint32_t id = q->id;
      std::memset(q, 0, sizeof *q);
      q->id = id;
      if (id == V4L2_CID_EXPOSURE_AUTO && config_.has_exposure) {
        q->type = V4L2_CTRL_TYPE_MENU, q->minimum = 0, q->maximum = 3, q->step = 1, q->default_value = 3;
        return 0;
      }
      if (id == V4L2_CID_EXPOSURE_ABSOLUTE && config_.has_exposure) {
        q->type = V4L2_CTRL_TYPE_INTEGER, q->minimum = config_.exposure_min, q->maximum = config_.exposure_max;
        q->step = 1, q->default_value = config_.exposure_default;
        return 0;
      }
      if (id == V4L2_CID_GAIN && config_.has_gain) {
        q->type = V4L2_CTRL_TYPE_INTEGER, q->minimum = config_.gain_min, q->maximum = config_.gain_max, q->step = 1;
        q->default_value = config_.gain_default;
        return 0;
      }
      return set_errno(EINVAL);
    }
    case VIDIOC_G_CTRL:
    case VIDIOC_S_CTRL: {
      auto* c = static_cast<v4l2_control*>(arg);
      const bool set = request == VIDIOC_S_CTRL;
      if (c->id == V4L2_CID_EXPOSURE_AUTO && config_.has_exposure) {
        if (set) {
          if (c->value < 0 || c->value > 3) return set_errno(ERANGE);
          exposure_auto_ = c->value;
        } else {
          c->value = exposure_auto_;
        }
        return 0;
      }
      if (c->id == V4L2_CID_EXPOSURE_ABSOLUTE && config_.has_exposure) {
        if (!set) {
          c->value = exposure_value_;
          return 0;
        }
        if (c->value < config_.exposure_min || c->value > config_.exposure_max) return set_errno(ERANGE);
        // UVC: the absolute exposure is only writable in manual mode.
        if (exposure_auto_ != V4L2_EXPOSURE_MANUAL && exposure_auto_ != V4L2_EXPOSURE_SHUTTER_PRIORITY) {
          return set_errno(EACCES);
        }
        if (ignore_exposure_) return 0;
        exposure_value_ = c->value;
        exposure_changes_.push_back({next_capture_ + static_cast<std::uint64_t>(config_.exposure_latency_frames), c->value});
        return 0;
      }
      if (c->id == V4L2_CID_GAIN && config_.has_gain) {
        if (!set) {
          c->value = gain_value_;
          return 0;
        }
        if (c->value < config_.gain_min || c->value > config_.gain_max) return set_errno(ERANGE);
        gain_value_ = c->value;
        gain_by_capture_.emplace_back(next_capture_, c->value);
        return 0;
      }
      return set_errno(EINVAL);
    }
    case VIDIOC_REQBUFS: {
      auto* r = static_cast<v4l2_requestbuffers*>(arg);
      if (r->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || r->memory != V4L2_MEMORY_MMAP) return set_errno(EINVAL);
      if (streaming_) return set_errno(EBUSY);
      if (r->count > 0 && !mapped_.empty()) return set_errno(EBUSY);
      buffers_.clear();
      done_order_.clear();
      r->count = std::min<std::uint32_t>(r->count, static_cast<std::uint32_t>(config_.max_buffers));
      buffers_.resize(r->count);
      for (Buffer& b : buffers_) b.data.assign(size_image_, 0);
      return 0;
    }
    case VIDIOC_QUERYBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->index >= buffers_.size()) return set_errno(EINVAL);
      b->length = static_cast<std::uint32_t>(buffers_[b->index].data.size());
      b->m.offset = b->index * kOffsetStride;
      b->flags = 0;
      return 0;
    }
    case VIDIOC_QBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->index >= buffers_.size() || b->memory != V4L2_MEMORY_MMAP) return set_errno(EINVAL);
      Buffer& buffer = buffers_[b->index];
      if (buffer.queued) return set_errno(EINVAL);
      buffer.queued = true;
      buffer.done = false;
      return 0;
    }
    case VIDIOC_DQBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (!streaming_) return set_errno(EINVAL);
      if (spurious_ > 0) {
        --spurious_;
        return set_errno(EAGAIN);
      }
      if (done_order_.empty()) return set_errno(EAGAIN);
      const std::uint32_t index = done_order_.front();
      done_order_.erase(done_order_.begin());
      Buffer& buffer = buffers_[index];
      buffer.queued = false;
      buffer.done = false;
      b->index = index;
      b->bytesused = buffer.bytesused;
      b->flags = buffer.flags;
      b->sequence = buffer.sequence;
      b->field = V4L2_FIELD_NONE;
      b->length = static_cast<std::uint32_t>(buffer.data.size());
      b->timestamp.tv_sec = buffer.timestamp_ns / 1000000000;
      b->timestamp.tv_usec = (buffer.timestamp_ns % 1000000000) / 1000;
      return 0;
    }
    case VIDIOC_STREAMON: {
      if (buffers_.empty()) return set_errno(EINVAL);
      if (!streaming_) {
        streaming_ = true;
        ++streamons_;
        stream_start_ns_ = now_ns();
        // The sequence counts from 0 after every STREAMON, as in videobuf2; the emulated
        // exposure history is in captures, so it moves along with it.
        for (ExposureChange& c : exposure_changes_) c.first_capture = 0;
        for (auto& g : gain_by_capture_) g.first = 0;
        next_capture_ = 0;
      }
      return 0;
    }
    case VIDIOC_STREAMOFF: {
      streaming_ = false;
      done_order_.clear();
      for (Buffer& b : buffers_) b.queued = b.done = false;
      return 0;
    }
    default:
      return set_errno(ENOTTY);
  }
}

void EmulatedV4l2Device::unplug() {
  std::lock_guard lock(mutex_);
  unplugged_ = true;
  changed_.notify_all();
}

void EmulatedV4l2Device::spurious_wakeups(int count) {
  std::lock_guard lock(mutex_);
  spurious_ = count;
}

void EmulatedV4l2Device::short_frame_at(std::uint64_t sequence) {
  std::lock_guard lock(mutex_);
  short_frames_.insert(sequence);
}

void EmulatedV4l2Device::error_flag_at(std::uint64_t sequence) {
  std::lock_guard lock(mutex_);
  error_frames_.insert(sequence);
}

void EmulatedV4l2Device::ignore_exposure(bool on) {
  std::lock_guard lock(mutex_);
  ignore_exposure_ = on;
}

void EmulatedV4l2Device::stall(bool on) {
  std::lock_guard lock(mutex_);
  stalled_ = on;
  changed_.notify_all();
}

std::uint32_t EmulatedV4l2Device::current_fourcc() const {
  std::lock_guard lock(mutex_);
  return fourcc_;
}

int EmulatedV4l2Device::streamons() const {
  std::lock_guard lock(mutex_);
  return streamons_;
}

bool EmulatedV4l2Device::all_unmapped() const {
  std::lock_guard lock(mutex_);
  return mapped_.empty();
}

}  // namespace omnilux::testing
