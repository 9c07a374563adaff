#include "drivers/stream_config.h"

#include <fmt/format.h>

namespace omnilux {

StreamConfig StreamConfig::from_options(const CameraOptions& options) {
  StreamConfig c;
  c.pixel_format = options.pixel_format;
  c.width = options.width;
  c.height = options.height;
  c.frame_rate_hz = options.frame_rate_hz;
  c.exposure_us = options.exposure_us;
  c.gain = options.gain;
  return c;
}

std::string describe_adjustments(const StreamConfig& requested, const StreamConfig& adjusted) {
  std::string out;
  auto change = [&](const char* field, const std::string& from, const std::string& to) {
    if (from == to) return;
    if (!out.empty()) out += ", ";
    out += fmt::format("{} {} -> {}", field, from, to);
  };
  auto number = [](double v) { return fmt::format("{}", v); };
  change("pixel_format", std::string(pixel_format_name(requested.pixel_format)),
         std::string(pixel_format_name(adjusted.pixel_format)));
  change("width", std::to_string(requested.width), std::to_string(adjusted.width));
  change("height", std::to_string(requested.height), std::to_string(adjusted.height));
  change("frame_rate_hz", number(requested.frame_rate_hz), number(adjusted.frame_rate_hz));
  change("exposure_us", number(requested.exposure_us), number(adjusted.exposure_us));
  change("gain", number(requested.gain), number(adjusted.gain));
  return out;
}

}  // namespace omnilux
