// One device a hardware backend sees, as `omnilux cameras` lists it; each backend fills
// what it knows and leaves the rest empty.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace omnilux {

struct DeviceInfo {
  std::string id;      // what [[cameras]].device takes: "/dev/video0", "Basler-21234567", a libcamera id
  std::string vendor;  // "Basler"
  std::string model;   // "HD Pro Webcam C920", "acA1300-60gm", a sensor name
  std::string serial;
  std::string driver;  // what carries it: a kernel driver ("uvcvideo"), a protocol ("GigEVision")
  std::string bus;     // where it sits: "usb-0000:00:14.0-1", an IP address
  std::vector<std::string> formats;  // in the backend's own names: fourccs, GenICam, libcamera
  bool has_exposure = false;
  double exposure_min_us = 0, exposure_max_us = 0;
  bool has_gain = false;
  double gain_min = 0, gain_max = 0;  // linear
  // Whether brackets can be exact (a software trigger); nullopt: the backend has no trigger.
  std::optional<bool> software_trigger;
  std::string error;  // set when the device was seen but could not be opened
};

}  // namespace omnilux
