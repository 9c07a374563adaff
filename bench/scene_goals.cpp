#include "bench/scene_goals.h"

#include <algorithm>
#include <cmath>

namespace omnilux::bench {

const std::vector<SceneGoal>& scene_goals() {
  static const std::vector<SceneGoal> goals = {
      {"room_size_rel", true, kRoomSizeGoal, {}},
      // A lamp along the C1–C2 baseline, and no further position configured to place it:
      // the corners off the baseline must still meet the goal.
      {"lamp_corner_rel", true, kLampCornerGoal, {{map_warning::kBlobNearBaseline, "lamp_corner_rel_off_baseline"}}},
      {"table_irradiance_rel", true, kTableIrradianceGoal, {}},
      {"psnr_object_db", false, kObjectPsnrGoalDb, {}},
      {"psnr_shadow_db", false, kShadowPsnrGoalDb, {}},
      {"shadow_ratio_mae", true, kShadowRatioMaeGoal, {}},
  };
  return goals;
}

GoalCheck check_scene_goals(const nlohmann::json& errors, const std::vector<MapWarning>& warnings) {
  GoalCheck check;
  for (const SceneGoal& goal : scene_goals()) {
    const nlohmann::json value = errors.value(goal.error, nlohmann::json());
    const double v = value.is_number() ? value.get<double>() : std::nan("");
    if (goal.error == "lamp_corner_rel" && errors.value("lamp_corners", 0) == 0) continue;  // nothing to measure
    const bool met = std::isfinite(v) && (goal.at_most ? v <= goal.bound : v >= goal.bound);
    if (met) continue;
    const auto holds_without = [&](const GoalExplanation& e) {
      const bool warned = std::any_of(warnings.begin(), warnings.end(), [&](const MapWarning& w) { return w.name == e.warning; });
      const nlohmann::json rest = errors.value(e.remaining, nlohmann::json());
      const double r = rest.is_number() ? rest.get<double>() : std::nan("");
      return warned && std::isfinite(r) && (goal.at_most ? r <= goal.bound : r >= goal.bound);
    };
    const auto reason = std::find_if(goal.explained_by.begin(), goal.explained_by.end(), holds_without);
    if (reason != goal.explained_by.end()) {
      check.explained.push_back(goal.error + ": " + reason->warning);
    } else {
      check.missed.push_back(goal.error);
    }
  }
  return check;
}

}  // namespace omnilux::bench
