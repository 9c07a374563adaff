#include "pipeline/map/map_options.h"

#include <cmath>

#include "core/checks.h"

namespace omnilux {

Problems MapOptions::validate() const {
  Problems problems;
  auto positive = [&](const char* field, double v) {
    if (!(v > 0) || !std::isfinite(v)) problems.push_back({field, "must be positive"});
  };
  if (feature_count < 10 || feature_count > 100000) problems.push_back({"feature_count", "must be in [10, 100000]"});
  if (!(feature_quality > 0 && feature_quality < 1)) problems.push_back({"feature_quality", "must be in (0, 1)"});
  positive("feature_min_distance_px", feature_min_distance_px);
  if (!(stereo_angle_tol_deg > 0 && stereo_angle_tol_deg < 10)) {
    problems.push_back({"stereo_angle_tol_deg", "must be in (0, 10) degrees"});
  }
  if (!(min_parallax_deg >= 0 && min_parallax_deg < 90)) {
    problems.push_back({"min_parallax_deg", "must be in [0, 90) degrees"});
  }
  if (falloff == FalloffModel::kFlatField && flat_field_file.empty()) {
    problems.push_back({"flat_field_file", "falloff = \"flat_field\" needs a flat-field image"});
  }
  if (falloff != FalloffModel::kFlatField && !flat_field_file.empty()) {
    problems.push_back({"flat_field_file", "only used with falloff = \"flat_field\""});
  }
  if (!(theta_max_deg > 0 && theta_max_deg <= 120)) problems.push_back({"theta_max_deg", "must be in (0, 120] degrees"});
  if (!(ground_height_m < 0) || !std::isfinite(ground_height_m)) {
    problems.push_back({"ground_height_m", "must be negative: the floor is below the table top (z = 0)"});
  } else {
    check::number(problems, "ground_height_m", ground_height_m, check::kCoordinateM);
  }
  check::number(problems, "rebuild_interval_s", rebuild_interval_s, check::kTimelineS);
  // 0 turns the light meter off; a change of e^100 in radiance is none a room makes.
  check::number(problems, "light_change_threshold", light_change_threshold, {0, 100, "(0: no metering)"});
  return problems;
}

}  // namespace omnilux
