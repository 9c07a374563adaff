// omnilux cameras: what each camera backend sees, with exposure and gain ranges.
#include <cstdio>
#include <iostream>
#include <set>
#include <sstream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "cli/command.h"
#include "core/strings.h"
#include "omnilux/build_config.h"

#if OMNILUX_WITH_ARAVIS
#include "drivers/aravis/aravis_camera.h"
#endif
#if OMNILUX_WITH_LIBCAMERA
#include "drivers/libcamera/libcamera_camera.h"
#endif
#if OMNILUX_WITH_V4L2
#include "drivers/v4l2/v4l2_camera.h"
#endif

namespace omnilux {
namespace {

std::string range(double lo, double hi, const char* unit) { return fmt::format("{:g}-{:g}{}", lo, hi, unit); }

[[maybe_unused]] void not_built(std::ostream& out, const char* backend, const char* option) {
  out << backend << ": not built into this omnilux (" << option << ")\n";
}

void list_v4l2(std::ostream& out) {
#if OMNILUX_WITH_V4L2
  const std::vector<V4l2DeviceInfo> devices = list_v4l2_devices();
  out << "v4l2: " << devices.size() << " capture device(s) under /dev/video*\n";
  for (const V4l2DeviceInfo& d : devices) {
    out << fmt::format("  {}  '{}' ({}, {})\n", d.path, d.card, d.driver, d.bus_info);
    out << "      formats " << (d.formats.empty() ? "none" : join(d.formats, ", ")) << "\n";
    out << "      exposure " << (d.has_exposure ? range(d.exposure_min_us, d.exposure_max_us, " us") : "not controllable")
        << ", gain " << (d.has_gain ? range(d.gain_min, d.gain_max, "x") : "not controllable") << "\n";
  }
#else
  not_built(out, "v4l2", "OMNILUX_WITH_V4L2=OFF or linux/videodev2.h missing");
#endif
}

#if OMNILUX_WITH_ARAVIS
void print_aravis(std::ostream& out, const AravisDeviceInfo& d) {
  out << fmt::format("  {}  {} {} (serial {}, {}{})\n", d.id, d.vendor, d.model, d.serial, d.protocol,
                     d.address.empty() ? "" : " at " + d.address);
  if (!d.error.empty()) {
    out << "      cannot open: " << d.error << "\n";
    return;
  }
  out << "      formats " << (d.pixel_formats.empty() ? "none" : join(d.pixel_formats, ", ")) << "\n";
  out << "      exposure " << range(d.exposure_min_us, d.exposure_max_us, " us") << ", gain "
      << (d.has_gain ? range(d.gain_min, d.gain_max, "x") : "not controllable") << ", "
      << (d.software_trigger ? "software trigger (exact brackets)" : "free-running only") << "\n";
}
#endif

bool list_aravis(std::ostream& out, const std::vector<std::string>& ids) {
#if OMNILUX_WITH_ARAVIS
  if (ids.empty()) {
    const std::vector<AravisDeviceInfo> devices = list_aravis_devices();
    out << "aravis: " << devices.size() << " device(s) discovered\n";
    for (const AravisDeviceInfo& d : devices) print_aravis(out, d);
    return true;
  }
  bool all = true;
  out << "aravis: " << ids.size() << " device(s) asked for\n";
  for (const std::string& id : ids) {
    Result<AravisDeviceInfo> d = query_aravis_device(id);
    if (d.ok()) {
      print_aravis(out, *d);
    } else {
      out << "  " << id << "  " << d.error().message << "\n";
      all = false;
    }
  }
  return all;
#else
  (void)ids;
  not_built(out, "aravis", "OMNILUX_WITH_ARAVIS=OFF or libaravis-dev missing");
  return true;
#endif
}

void list_libcamera(std::ostream& out) {
#if OMNILUX_WITH_LIBCAMERA
  Result<std::vector<LibcameraDeviceInfo>> devices = list_libcamera_devices();
  if (!devices.ok()) {
    out << "libcamera: " << devices.error().message << "\n";
    return;
  }
  out << "libcamera: " << devices->size() << " camera(s)\n";
  for (const LibcameraDeviceInfo& d : *devices) {
    out << fmt::format("  {}  {}\n", d.id, d.model.empty() ? "(no model name)" : d.model);
    out << "      raw formats " << (d.pixel_formats.empty() ? "none" : join(d.pixel_formats, ", ")) << "\n";
    out << "      exposure " << (d.has_exposure ? range(d.exposure_min_us, d.exposure_max_us, " us") : "not controllable")
        << ", analogue gain " << (d.has_gain ? range(d.gain_min, d.gain_max, "x") : "not controllable") << "\n";
  }
#else
  not_built(out, "libcamera", "OMNILUX_WITH_LIBCAMERA=OFF or libcamera-dev missing");
#endif
}

class CamerasCommand : public Command {
 public:
  void configure(CLI::App& app) override {
    app.add_option("--driver", drivers_, "Only these backends: v4l2, aravis, libcamera (default: all)")
        ->check(CLI::IsMember({"v4l2", "aravis", "libcamera"}));
    app.add_option("--aravis-device", aravis_ids_,
                   "Query this Aravis device id or IP address instead of discovering (repeatable); "
                   "\"Fake_1\" is Aravis's simulated camera");
    app.footer(
        "Device ids and nodes are what [[cameras]].device takes. Aravis discovery broadcasts on every network "
        "interface; --aravis-device asks one camera directly.\nExit status: 0, or 1 when an --aravis-device "
        "cannot be opened.");
  }

  int run() override {
    const std::set<std::string> wanted(drivers_.begin(), drivers_.end());
    auto want = [&](const char* d) { return wanted.empty() || wanted.count(d); };
    bool ok = true;
    if (want("v4l2")) list_v4l2(std::cout);
    if (want("aravis")) ok = list_aravis(std::cout, aravis_ids_);
    if (want("libcamera")) list_libcamera(std::cout);
    return ok ? 0 : 1;
  }

 private:
  std::vector<std::string> drivers_;
  std::vector<std::string> aravis_ids_;
};

}  // namespace

std::unique_ptr<Command> make_cameras_command() { return std::make_unique<CamerasCommand>(); }

}  // namespace omnilux
