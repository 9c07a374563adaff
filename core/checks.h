// The one place where a number from outside (a config, a scene, a CLI option, a
// recording, saved state, a JSON file) is checked before it is used: finite, in a
// range with a unit, and described the same way everywhere ("must be in [-1000, 1000] m,
// is 1e+300"). The modules' validate() functions and the readers call these; the ranges
// shared by several inputs are named here once.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "core/problem.h"

namespace omnilux::check {

// A closed interval [lo, hi], or open at an end, of a quantity in `unit`.
struct Range {
  double lo;
  double hi;
  std::string_view unit;  // "m", "s", "" for a pure number
  bool lo_open = false;
  bool hi_open = false;
};

// A rig fits in a room or a courtyard. Past a kilometre a coordinate is a typo, and
// Embree intersects in float: its precision at 1 km is still well under a millimetre.
inline constexpr double kMaxWorldM = 1000;
inline constexpr Range kCoordinateM{-kMaxWorldM, kMaxWorldM, "m"};
inline constexpr Range kPositiveLengthM{0, kMaxWorldM, "m", true};
inline constexpr Range kLengthM{0, kMaxWorldM, "m"};
// Rotations as written in configs; a full turn either way covers every way of writing one.
inline constexpr Range kAngleDeg{-360, 360, "°"};
// Radiance in the scene's linear units. Sunlight on a 1-unit white is about 1e5 of them;
// past 1e9 the renderer's sums over a dome overflow a float image's range.
inline constexpr Range kRadiance{0, 1e9, "radiance units"};
// Viewport linear value per unit of map radiance (the photometric link): a camera that
// maps a unit of radiance past a million of its own units saturates on any room light.
inline constexpr Range kPhotometricScale{0, 1e6, ""};
// Times on a light timeline (about 115 days): past that a time is a typo, and it must
// stay well inside a steady clock's range once added to a start.
inline constexpr Range kTimelineS{0, 1e7, "s"};
// Exposures in µs (0: the camera's setting). A sensor that integrates for more than
// 100 s is not filming a room.
inline constexpr Range kExposureUs{0, 1e8, "µs"};
inline constexpr Range kPositiveExposureUs{0, 1e8, "µs", true};
// A camera's analogue gain: past 80 dB a typo rather than a sensor.
inline constexpr Range kGain{0, 1e4, "", true};
// Past 1 kHz no camera of a rig streams, and the frame period would be below the clock's tick.
inline constexpr Range kFrameRateHz{0, 1000, "Hz", true};
// Reflectances and other fractions.
inline constexpr Range kUnitInterval{0, 1, ""};
// A pixel offset on a frame of at most kMaxImageSidePx (below) a side.
inline constexpr Range kPixelOffsetPx{-16384, 16384, "px"};
// One camera frame: a side past 16384 px is no sensor, and its float image would not fit.
inline constexpr std::int64_t kMaxImageSidePx = 16384;
// Worker threads: beyond this many a machine runs out of stacks before it gains speed.
inline constexpr std::int64_t kMaxThreads = 256;

// Nothing when `v` is in `range`, else why not ("must be finite", "must be in (0, 1000] m, is -2").
std::optional<std::string> violation(double v, const Range& range);
// The same for integers in [lo, hi].
std::optional<std::string> violation(std::int64_t v, std::int64_t lo, std::int64_t hi, std::string_view unit = "");

// "(0, 1000] m"
std::string describe(const Range& range);
// The shortest text that reads back as `v` ("0.025", "1e+300", "nan").
std::string format_number(double v);

// Appends a Problem for `field` when the value is out of range; true when it is in.
bool number(Problems& problems, const std::string& field, double v, const Range& range);
bool integer(Problems& problems, const std::string& field, std::int64_t v, std::int64_t lo, std::int64_t hi,
             std::string_view unit = "");
// Every element; the problem names the first bad one ("position_m[0]").
template <class Values>
bool numbers(Problems& problems, const std::string& field, const Values& values, const Range& range) {
  std::size_t i = 0;
  for (double v : values) {
    if (!number(problems, field + "[" + std::to_string(i) + "]", v, range)) return false;
    ++i;
  }
  return true;
}

}  // namespace omnilux::check
