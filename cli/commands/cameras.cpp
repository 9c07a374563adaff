// omnilux cameras: what each camera backend sees, with exposure and gain ranges.
#include <iostream>
#include <set>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "cli/command.h"
#include "core/strings.h"
#include "drivers/builtin_backends.h"

namespace omnilux {
namespace {

std::string range(double lo, double hi, const char* unit) { return fmt::format("{:g}-{:g}{}", lo, hi, unit); }

void print_device(std::ostream& out, const DeviceInfo& d) {
  std::string title = d.vendor.empty() ? d.model : d.model.empty() ? d.vendor : d.vendor + " " + d.model;
  std::vector<std::string> details;
  if (!d.serial.empty()) details.push_back("serial " + d.serial);
  if (!d.driver.empty() || !d.bus.empty()) {
    details.push_back(d.driver.empty() ? d.bus : d.bus.empty() ? d.driver : d.driver + " at " + d.bus);
  }
  out << fmt::format("  {}  {}{}\n", d.id, title.empty() ? "(no model name)" : title,
                     details.empty() ? "" : " (" + join(details, ", ") + ")");
  if (!d.error.empty()) {
    out << "      cannot open: " << d.error << "\n";
    return;
  }
  out << "      formats " << (d.formats.empty() ? "none" : join(d.formats, ", ")) << "\n";
  out << "      exposure " << (d.has_exposure ? range(d.exposure_min_us, d.exposure_max_us, " us") : "not controllable")
      << ", gain " << (d.has_gain ? range(d.gain_min, d.gain_max, "x") : "not controllable");
  if (d.software_trigger) out << (*d.software_trigger ? ", software trigger (exact brackets)" : ", free-running only");
  out << "\n";
}

// False when a device asked for by id cannot be opened.
bool list_backend(std::ostream& out, const BuiltinBackend& backend, const std::vector<std::string>& ids) {
  const std::string_view kind = driver_kind_name(backend.kind);
  if (ids.empty() || !backend.query) {
    Result<std::vector<DeviceInfo>> devices = backend.list();
    if (!devices.ok()) {
      out << kind << ": " << devices.error().message << "\n";
      return true;
    }
    out << kind << ": " << devices->size() << " " << backend.listed << "\n";
    for (const DeviceInfo& d : *devices) print_device(out, d);
    return true;
  }
  bool all = true;
  out << kind << ": " << ids.size() << " device(s) asked for\n";
  for (const std::string& id : ids) {
    Result<DeviceInfo> d = backend.query(id);
    if (d.ok()) {
      print_device(out, *d);
    } else {
      out << "  " << id << "  " << d.error().message << "\n";
      all = false;
    }
  }
  return all;
}

class CamerasCommand : public Command {
 public:
  void configure(CLI::App& app) override {
    std::vector<std::string> listing;
    for (const BuiltinBackend& b : builtin_backends()) {
      if (b.list) listing.emplace_back(driver_kind_name(b.kind));
    }
    app.add_option("--driver", drivers_, "Only these backends: " + join(listing, ", ") + " (default: all)")
        ->check(CLI::IsMember(listing));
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
    bool ok = true;
    for (const BuiltinBackend& b : builtin_backends()) {
      const std::string kind(driver_kind_name(b.kind));
      if (!b.list || (!wanted.empty() && !wanted.count(kind))) continue;
      const std::vector<std::string> none;
      ok = list_backend(std::cout, b, b.kind == DriverKind::kAravis ? aravis_ids_ : none) && ok;
    }
    return ok ? 0 : 1;
  }

 private:
  std::vector<std::string> drivers_;
  std::vector<std::string> aravis_ids_;
};

}  // namespace

std::unique_ptr<Command> make_cameras_command() { return std::make_unique<CamerasCommand>(); }

}  // namespace omnilux
