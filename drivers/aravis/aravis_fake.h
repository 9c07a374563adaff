// Aravis's own simulated cameras, for tests and benchmarks: the in-process "Fake"
// interface (device "Fake_1", frames from Aravis's diagonal ramp) and the GigE Vision
// fake camera (ArvGvFakeCamera) serving on the loopback interface, whose frames can be
// filled by a callback and whose stream packets can be dropped at a given ratio.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>

#include <opencv2/core/mat.hpp>

#include "core/result.h"
#include "drivers/camera_options.h"
#include "drivers/frame.h"
#include "drivers/pixel_format.h"

namespace omnilux {

// Makes the in-process "Fake" interface visible to device discovery.
void enable_aravis_fake_interface();
inline constexpr const char* kAravisFakeDeviceId = "Fake_1";

// What the fake sensor is asked to expose, at the moment it fills a frame.
struct AravisFakeFrame {
  int width = 0, height = 0;
  PixelFormat pixel_format = PixelFormat::kMono8;
  double exposure_us = 0;  // the ExposureTime register now
  double gain = 0;         // the gain register now (device units)
  unsigned char* data = nullptr;
  std::size_t bytes = 0;   // width * height * bytes per pixel
};
// Fills `frame.data`; runs on the fake camera's thread.
using AravisFakeFill = std::function<void(const AravisFakeFrame& frame)>;

// A fill that serves images: `render` returns the frame the sensor records for what it
// is asked to expose, in the pixel format's native layout (pixel_format_cv_type) at the
// frame's size. An image that does not fit is an error logged once per fill, and the
// frame goes out black.
using AravisFakeRender = std::function<cv::Mat(const AravisFakeFrame& frame)>;
AravisFakeFill aravis_fill_from_images(AravisFakeRender render);

// A fisheye camera of the Aravis backend at `device`, as tests and benchmarks open the
// fakes: mono8, streaming at 1 ms.
CameraOptions aravis_fake_fisheye_options(const std::string& device, int width, int height,
                                          double frame_rate_hz = 25);

// Aravis's diagonal ramp (arvfakecamera.c), the frames of the fakes without a fill:
// ((x + frame_id + y) mod 255) · scale, scale = 1 + gain + log10(exposure / 10 ms),
// truncated to [0, 255]; frame_id is the device's 16-bit counter (1 to 65535) behind
// the backend's extended sequence number.
int aravis_ramp_pixel(int x, int y, std::uint64_t frame_id, double exposure_us, double gain);
std::uint64_t aravis_fake_frame_id(std::uint64_t sequence);
// Pixels of a mono8 frame that differ from the ramp at the frame's own tags.
int aravis_ramp_mismatches(const Frame& frame);

// One per machine at a time: it binds the GigE Vision control port (3956) of 127.0.0.1,
// so start() first takes a lock file that processes running fake servers share, waiting
// up to `lock_timeout` for it.
class AravisGvFakeServer {
 public:
  // Serves a GigE Vision fake camera with `serial` on 127.0.0.1. `seed` seeds the packet
  // loss (GLib's global random generator).
  static Result<std::unique_ptr<AravisGvFakeServer>> start(const std::string& serial, double packet_loss = 0,
                                                           std::uint32_t seed = 1,
                                                           std::chrono::seconds lock_timeout = std::chrono::seconds(120));
  ~AravisGvFakeServer();
  AravisGvFakeServer(const AravisGvFakeServer&) = delete;
  AravisGvFakeServer& operator=(const AravisGvFakeServer&) = delete;

  // The device to open: its address, 127.0.0.1. Opening by address needs no discovery,
  // whose broadcasts would leave the loopback interface.
  std::string device_id() const;
  // Fraction of stream packets (leader, data, trailer) dropped, in [0, 1].
  void set_packet_loss(double ratio);
  // Rate at which the fake sensor looks for a software trigger (Aravis default: 25 Hz).
  void set_trigger_frequency(double hz);
  // Empty: Aravis's diagonal ramp.
  void set_fill(AravisFakeFill fill);
  // Overwrites the exposure register, as a camera that ignores a change would.
  void write_exposure_register(double exposure_us);
  // The camera goes away (control and stream sockets close), and comes back.
  void stop();
  Status restart();
  bool running() const;

 private:
  struct Impl;
  explicit AravisGvFakeServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace omnilux
