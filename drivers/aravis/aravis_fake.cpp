#include "drivers/aravis/aravis_fake.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <thread>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <arv.h>

#include "core/log.h"

namespace omnilux {
namespace {

bool to_pixel_format(ArvPixelFormat arv, PixelFormat* out) {
  switch (arv) {
    case ARV_PIXEL_FORMAT_MONO_8: *out = PixelFormat::kMono8; return true;
    case ARV_PIXEL_FORMAT_MONO_16: *out = PixelFormat::kMono16; return true;
    case ARV_PIXEL_FORMAT_RGB_8_PACKED: *out = PixelFormat::kRgb8; return true;
    case ARV_PIXEL_FORMAT_BAYER_RG_8: *out = PixelFormat::kBayerRg8; return true;
    case ARV_PIXEL_FORMAT_BAYER_GB_8: *out = PixelFormat::kBayerGb8; return true;
    case ARV_PIXEL_FORMAT_BAYER_GR_8: *out = PixelFormat::kBayerGr8; return true;
    case ARV_PIXEL_FORMAT_BAYER_BG_8: *out = PixelFormat::kBayerBg8; return true;
    default: return false;
  }
}

}  // namespace

void enable_aravis_fake_interface() { arv_enable_interface("Fake"); }

AravisFakeFill aravis_fill_from_images(AravisFakeRender render) {
  auto warned = std::make_shared<std::atomic<bool>>(false);
  return [render = std::move(render), warned](const AravisFakeFrame& f) {
    const cv::Mat image = render(f);
    const int type = pixel_format_cv_type(f.pixel_format);
    if (image.rows == f.height && image.cols == f.width && image.type() == type && image.isContinuous() &&
        image.total() * image.elemSize() == f.bytes) {
      std::memcpy(f.data, image.data, f.bytes);
      return;
    }
    std::memset(f.data, 0, f.bytes);
    if (!warned->exchange(true)) {
      module_logger("aravis")->error("fake camera fill: an image of {}x{} (type {}) for a {}x{} {} frame", image.cols,
                                     image.rows, image.type(), f.width, f.height, pixel_format_name(f.pixel_format));
    }
  };
}

CameraOptions aravis_fake_fisheye_options(const std::string& device, int width, int height, double frame_rate_hz) {
  CameraOptions o;
  o.name = "fisheye";
  o.role = CameraRole::kFisheye;
  o.driver = DriverKind::kAravis;
  o.device = device;
  o.pixel_format = PixelFormat::kMono8;
  o.width = width;
  o.height = height;
  o.exposure_us = 1000;
  o.frame_rate_hz = frame_rate_hz;
  return o;
}

int aravis_ramp_pixel(int x, int y, std::uint64_t frame_id, double exposure_us, double gain) {
  const double scale = 1.0 + gain + std::log10(exposure_us / 10000.0);
  const double v = static_cast<double>((x + frame_id + y) % 255) * scale;
  return static_cast<int>(std::clamp(v, 0.0, 255.0));
}

std::uint64_t aravis_fake_frame_id(std::uint64_t sequence) { return (sequence - 1) % 65535 + 1; }

int aravis_ramp_mismatches(const Frame& f) {
  const std::uint64_t id = aravis_fake_frame_id(f.sequence);
  int mismatches = 0;
  for (int y = 0; y < f.height; ++y) {
    for (int x = 0; x < f.width; ++x) {
      mismatches += f.image.at<unsigned char>(y, x) != aravis_ramp_pixel(x, y, id, f.exposure_us, f.gain);
    }
  }
  return mismatches;
}

// The lock file that serialises fake GigE Vision servers on this machine.
constexpr const char* kPortLock = "/tmp/omnilux-aravis-gv-fake.lock";

struct AravisGvFakeServer::Impl {
  ~Impl() {
    destroy();
    if (lock_fd >= 0) ::close(lock_fd);  // releases the flock
  }
  int lock_fd = -1;
  std::string serial;
  double loss = 0;
  double trigger_hz = 25.0;
  ArvGvFakeCamera* camera = nullptr;
  std::mutex fill_mutex;
  AravisFakeFill fill;

  static void fill_callback(ArvBuffer* buffer, void* self, guint32 exposure_us, guint32 gain,
                            ArvPixelFormat arv_format) {
    auto* impl = static_cast<Impl*>(self);
    std::lock_guard lock(impl->fill_mutex);
    PixelFormat format;
    if (!impl->fill || !to_pixel_format(arv_format, &format)) return;
    AravisFakeFrame frame;
    frame.width = arv_buffer_get_image_width(buffer);
    frame.height = arv_buffer_get_image_height(buffer);
    frame.pixel_format = format;
    frame.exposure_us = exposure_us;
    frame.gain = gain;
    std::size_t ignored = 0;
    // The fake camera sends the whole payload of this buffer, whatever it records as
    // received; its data pointer is the start of the image.
    frame.data = static_cast<unsigned char*>(const_cast<void*>(arv_buffer_get_data(buffer, &ignored)));
    frame.bytes = static_cast<std::size_t>(frame.width) * frame.height * (ARV_PIXEL_FORMAT_BIT_PER_PIXEL(arv_format) / 8);
    if (frame.data) impl->fill(frame);
  }

  Status create() {
    camera = arv_gv_fake_camera_new("127.0.0.1", serial.c_str());
    if (!camera || !arv_gv_fake_camera_is_running(camera)) {
      if (camera) g_object_unref(camera);
      camera = nullptr;
      return fail(ErrorCode::kRuntime, "the GigE Vision fake camera '" + serial + "' did not start on 127.0.0.1");
    }
    g_object_set(camera, "gvsp-lost-ratio", loss, nullptr);
    ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(camera);
    arv_fake_camera_set_trigger_frequency(fake, trigger_hz);
    arv_fake_camera_set_fill_pattern(fake, fill ? &Impl::fill_callback : nullptr, this);
    return {};
  }

  void destroy() {
    if (camera) g_object_unref(camera);
    camera = nullptr;
  }
};

AravisGvFakeServer::AravisGvFakeServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

AravisGvFakeServer::~AravisGvFakeServer() = default;

Result<std::unique_ptr<AravisGvFakeServer>> AravisGvFakeServer::start(const std::string& serial, double packet_loss,
                                                                      std::uint32_t seed,
                                                                      std::chrono::seconds lock_timeout) {
  auto impl = std::make_unique<Impl>();
  impl->lock_fd = ::open(kPortLock, O_RDWR | O_CREAT | O_CLOEXEC, 0666);
  if (impl->lock_fd < 0) {
    return fail(ErrorCode::kIo, std::string("cannot open ") + kPortLock + ": " + std::strerror(errno));
  }
  const auto deadline = std::chrono::steady_clock::now() + lock_timeout;
  while (::flock(impl->lock_fd, LOCK_EX | LOCK_NB) != 0) {
    if (std::chrono::steady_clock::now() > deadline) {
      return fail(ErrorCode::kTimeout, "another GigE Vision fake camera holds 127.0.0.1:3956 (" +
                                           std::string(kPortLock) + ")");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  g_random_set_seed(seed);
  impl->serial = serial;
  impl->loss = packet_loss;
  if (Status s = impl->create(); !s) return s.error();
  return std::unique_ptr<AravisGvFakeServer>(new AravisGvFakeServer(std::move(impl)));
}

std::string AravisGvFakeServer::device_id() const { return "127.0.0.1"; }

void AravisGvFakeServer::set_packet_loss(double ratio) {
  impl_->loss = ratio;
  if (impl_->camera) g_object_set(impl_->camera, "gvsp-lost-ratio", ratio, nullptr);
}

void AravisGvFakeServer::set_trigger_frequency(double hz) {
  impl_->trigger_hz = hz;
  if (impl_->camera) arv_fake_camera_set_trigger_frequency(arv_gv_fake_camera_get_fake_camera(impl_->camera), hz);
}

void AravisGvFakeServer::set_fill(AravisFakeFill fill) {
  {
    std::lock_guard lock(impl_->fill_mutex);
    impl_->fill = std::move(fill);
  }
  if (impl_->camera) {
    arv_fake_camera_set_fill_pattern(arv_gv_fake_camera_get_fake_camera(impl_->camera),
                                     impl_->fill ? &Impl::fill_callback : nullptr, impl_.get());
  }
}

void AravisGvFakeServer::write_exposure_register(double exposure_us) {
  if (!impl_->camera) return;
  arv_fake_camera_write_register(arv_gv_fake_camera_get_fake_camera(impl_->camera),
                                 ARV_FAKE_CAMERA_REGISTER_EXPOSURE_TIME_US, static_cast<guint32>(exposure_us));
}

void AravisGvFakeServer::stop() { impl_->destroy(); }

Status AravisGvFakeServer::restart() {
  if (impl_->camera) return {};
  return impl_->create();
}

bool AravisGvFakeServer::running() const { return impl_->camera != nullptr; }

}  // namespace omnilux
