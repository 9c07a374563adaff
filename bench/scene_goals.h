// The accuracy goals every scene of the hard-case matrix (bench scenes) is held to, and
// the check of one scene's errors against them. A goal a scene misses for a physical
// reason that the map itself detects and names (a MapWarning) counts as explained, not
// missed, when the rest of the scene meets it: the reason is the warning's.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pipeline/map/radiance_map.h"

namespace omnilux::bench {

inline constexpr double kRoomSizeGoal = 0.02;         // room_size_rel at most
inline constexpr double kLampCornerGoal = 0.01;       // lamp_corner_rel at most (of the distance)
inline constexpr double kTableIrradianceGoal = 0.03;  // table_irradiance_rel at most
inline constexpr double kObjectPsnrGoalDb = 35;       // psnr_object_db at least
inline constexpr double kShadowPsnrGoalDb = 35;       // psnr_shadow_db at least
inline constexpr double kShadowRatioMaeGoal = 0.02;   // shadow_ratio_mae at most

// A map warning that explains a miss by a physical limit of the rig, when the goal still
// holds on `remaining`: the error measured without what the warning names.
struct GoalExplanation {
  std::string warning;
  std::string remaining;
};

struct SceneGoal {
  std::string error;      // the key in a row's errors
  bool at_most = true;    // the value must not exceed `bound` (else: not fall below it)
  double bound = 0;
  std::vector<GoalExplanation> explained_by;
};
const std::vector<SceneGoal>& scene_goals();

struct GoalCheck {
  std::vector<std::string> missed;     // the goals' error keys, unexplained
  std::vector<std::string> explained;  // "error: warning" for misses a warning explains
};

// `errors` holds the keys of scene_goals(); a key that is absent or not finite misses
// its goal, except lamp_corner_rel when the scene has no lamp corner both cameras see.
GoalCheck check_scene_goals(const nlohmann::json& errors, const std::vector<MapWarning>& warnings);

}  // namespace omnilux::bench
