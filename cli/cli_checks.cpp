#include "cli/cli_checks.h"

#include <charconv>
#include <string>

namespace omnilux {

CLI::Validator within(const check::Range& range) {
  return CLI::Validator(
      [range](std::string& text) -> std::string {
        double v = 0;
        const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
        if (ec != std::errc() || end != text.data() + text.size()) return "'" + text + "' is not a number";
        return check::violation(v, range).value_or("");
      },
      check::describe(range));
}

CLI::Validator within(std::int64_t lo, std::int64_t hi, std::string_view unit) {
  const std::string description = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  return CLI::Validator(
      [lo, hi, unit = std::string(unit)](std::string& text) -> std::string {
        std::int64_t v = 0;
        const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
        if (ec != std::errc() || end != text.data() + text.size()) return "'" + text + "' is not an integer";
        return check::violation(v, lo, hi, unit).value_or("");
      },
      description);
}

}  // namespace omnilux
