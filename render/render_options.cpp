#include "render/render_options.h"

#include <algorithm>
#include <cmath>

#include "core/checks.h"

namespace omnilux {

Problems RenderOptions::validate() const {
  Problems problems;
  if (dome_frequency < 1 || dome_frequency > 128) problems.push_back({"dome_frequency", "must be in [1, 128]"});
  if (!(irradiance_rel_error >= 0 && irradiance_rel_error < 1)) {
    problems.push_back({"irradiance_rel_error", "must be in [0, 1) (0 uses dome_frequency as is)"});
  }
  if (edge_samples < 1 || edge_samples > 64) problems.push_back({"edge_samples", "must be in [1, 64]"});
  check::integer(problems, "threads", threads, 0, check::kMaxThreads, "(0: all cores)");
  const auto& e = table_extent_m;
  if (!check::numbers(problems, "table_extent_m", e, check::kCoordinateM)) return problems;
  const bool unbounded = e[0] == 0 && e[1] == 0 && e[2] == 0 && e[3] == 0;
  if (!unbounded && !(e[0] < e[2] && e[1] < e[3] && e[0] <= 0 && e[2] >= 0 && e[1] <= 0 && e[3] >= 0)) {
    problems.push_back({"table_extent_m", "must be [xmin, ymin, xmax, ymax] around the board's origin, or all 0"});
  }
  return problems;
}

Problems PhotometryOptions::validate() const {
  Problems problems;
  const bool all_zero = sensitivity == std::array<double, 3>{0, 0, 0};
  const bool all_positive =
      std::all_of(sensitivity.begin(), sensitivity.end(), [](double v) { return v > 0 && std::isfinite(v); });
  if (!all_zero && !all_positive) {
    problems.push_back({"sensitivity", "must be three positive finite numbers, or all zero (not calibrated)"});
  }
  return problems;
}

}  // namespace omnilux
