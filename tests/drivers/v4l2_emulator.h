// An emulated V4L2 capture device behind the V4l2DeviceIo seam, for testing the V4L2
// backend without a kernel driver. It follows the V4L2 specification where the backend
// relies on it: S_FMT/TRY_FMT adjust the request to the nearest supported size and fall
// back to the first format for an unknown fourcc, with rows padded to an alignment;
// REQBUFS may grant fewer buffers than asked; a sensor captures into queued buffers at a
// fixed frame period (dropping frames, with a gap in the sequence, when none is queued);
// DQBUF on the non-blocking descriptor fails with EAGAIN when no frame is done; an
// exposure set through V4L2_CID_EXPOSURE_ABSOLUTE (100 µs units) takes effect
// `exposure_latency_frames` captures later; after unplug() poll reports POLLERR, DQBUF
// fails with EIO and every other call with ENODEV.
//
// Pixels follow the exposure actually applied: value = min(255, scene(x, y) · exposure_us
// / 1000 · gain / default_gain), scene values in [0.5, 8], so the truth of every frame is
// known (applied_exposure_us()).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "drivers/v4l2/device_io.h"

namespace omnilux::testing {

struct EmulatedV4l2Config {
  std::string path = "/dev/video7";
  std::string card = "Emulated UVC Camera";
  std::vector<std::uint32_t> formats;               // empty: YUYV, MJPG, GREY, RGB3, BGR3, RGGB
  std::vector<std::pair<int, int>> sizes = {{320, 240}, {640, 480}};
  std::size_t stride_alignment = 64;                // bytes per line are padded to this
  int max_buffers = 3;                              // REQBUFS grants at most this many
  double frame_period_s = 0.002;
  int exposure_latency_frames = 1;                  // captures before a new exposure applies
  bool has_exposure = true;
  int exposure_min = 1, exposure_max = 2000, exposure_default = 100;  // 100 µs units
  bool has_gain = true;
  int gain_min = 0, gain_max = 255, gain_default = 32;
  bool implements_try_fmt = true;
};

class EmulatedV4l2Device final : public V4l2DeviceIo {
 public:
  explicit EmulatedV4l2Device(EmulatedV4l2Config config = {});
  ~EmulatedV4l2Device() override;

  // ---- V4l2DeviceIo ----
  int open(const char* path, int flags) override;
  int close(int fd) override;
  int ioctl(int fd, unsigned long request, void* arg) override;
  void* mmap(std::size_t length, int prot, int flags, int fd, off_t offset) override;
  int munmap(void* address, std::size_t length) override;
  int poll(int fd, short events, short* revents, int timeout_ms) override;

  // ---- faults ----
  void unplug();
  void spurious_wakeups(int count);                  // next `count` DQBUFs fail with EAGAIN
  void short_frame_at(std::uint64_t sequence);       // bytesused of half a frame
  void error_flag_at(std::uint64_t sequence);        // V4L2_BUF_FLAG_ERROR
  void ignore_exposure(bool on);                     // S_CTRL accepted, value not stored
  void stall(bool on);                               // the sensor stops delivering

  // ---- truth ----
  // The exposure the sensor applied to the frame of `sequence`, in µs.
  double applied_exposure_us(std::uint64_t sequence) const;
  double scene(int x, int y) const;
  std::uint32_t current_fourcc() const;
  int streamons() const;
  bool all_unmapped() const;

 private:
  struct Buffer {
    std::vector<unsigned char> data;
    std::uint32_t bytesused = 0;
    std::uint32_t flags = 0;
    std::uint32_t sequence = 0;
    std::int64_t timestamp_ns = 0;
    bool queued = false;
    bool done = false;
  };
  struct ExposureChange {
    std::uint64_t first_capture;
    int value;
  };

  int ioctl_locked(unsigned long request, void* arg);
  void adjust_format(void* v4l2_format_arg) const;
  void catch_up_locked(std::int64_t now_ns);
  void capture_locked(Buffer& buffer, std::uint64_t sequence, std::int64_t timestamp_ns);
  int exposure_for_capture_locked(std::uint64_t sequence) const;
  cv::Mat render_bgr_locked(std::uint64_t sequence) const;

  EmulatedV4l2Config config_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::set<int> open_fds_;
  int next_fd_ = 100;
  bool unplugged_ = false;
  bool streaming_ = false;
  bool stalled_ = false;
  bool ignore_exposure_ = false;
  int spurious_ = 0;
  std::set<std::uint64_t> short_frames_, error_frames_;
  std::uint32_t fourcc_;
  int width_, height_;
  std::size_t bytes_per_line_ = 0, size_image_ = 0;
  std::vector<Buffer> buffers_;
  std::set<const void*> mapped_;
  std::vector<std::uint32_t> done_order_;
  std::int64_t stream_start_ns_ = 0;
  std::uint64_t next_capture_ = 0;  // captures (slots) so far, delivered or dropped
  int exposure_auto_ = 3;           // V4L2_EXPOSURE_APERTURE_PRIORITY, as UVC cameras start
  int exposure_value_;
  int gain_value_;
  std::vector<ExposureChange> exposure_changes_;
  std::vector<std::pair<std::uint64_t, int>> gain_by_capture_;
  int streamons_ = 0;
};

}  // namespace omnilux::testing
