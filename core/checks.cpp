#include "core/checks.h"

#include <charconv>
#include <cmath>

namespace omnilux::check {

std::string format_number(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buffer[32];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v);
  return ec == std::errc() ? std::string(buffer, end) : std::to_string(v);
}

std::string describe(const Range& range) {
  std::string text = (range.lo_open ? "(" : "[") + format_number(range.lo) + ", " + format_number(range.hi) +
                     (range.hi_open ? ")" : "]");
  if (!range.unit.empty()) text += " " + std::string(range.unit);
  return text;
}

std::optional<std::string> violation(double v, const Range& range) {
  if (!std::isfinite(v)) return "must be a finite number in " + describe(range) + ", is " + format_number(v);
  const bool above_lo = range.lo_open ? v > range.lo : v >= range.lo;
  const bool below_hi = range.hi_open ? v < range.hi : v <= range.hi;
  if (above_lo && below_hi) return std::nullopt;
  return "must be in " + describe(range) + ", is " + format_number(v);
}

std::optional<std::string> violation(std::int64_t v, std::int64_t lo, std::int64_t hi, std::string_view unit) {
  if (v >= lo && v <= hi) return std::nullopt;
  std::string text = "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  if (!unit.empty()) text += " " + std::string(unit);
  return text + ", is " + std::to_string(v);
}

bool number(Problems& problems, const std::string& field, double v, const Range& range) {
  auto why = violation(v, range);
  if (why) problems.push_back({field, std::move(*why)});
  return !why;
}

bool integer(Problems& problems, const std::string& field, std::int64_t v, std::int64_t lo, std::int64_t hi,
             std::string_view unit) {
  auto why = violation(v, lo, hi, unit);
  if (why) problems.push_back({field, std::move(*why)});
  return !why;
}

}  // namespace omnilux::check
