// The hard-case matrix's goals: a value past its bound misses, an absent or NaN one
// too, a scene without lamp corners has none to miss, and a map warning that names the
// physical limit explains a miss instead.
#include "bench/scene_goals.h"

#include <cmath>

#include <gtest/gtest.h>

namespace omnilux::bench {
namespace {

nlohmann::json all_met() {
  return {{"room_size_rel", 0.01},     {"lamp_corner_rel", 0.005}, {"lamp_corners", 8},
          {"table_irradiance_rel", 0.01}, {"psnr_object_db", 40.0}, {"psnr_shadow_db", 50.0},
          {"shadow_ratio_mae", 0.005}};
}

TEST(SceneGoals, MetWhenEveryValueIsWithinItsBound) {
  const GoalCheck check = check_scene_goals(all_met(), {});
  EXPECT_TRUE(check.missed.empty());
  EXPECT_TRUE(check.explained.empty());
}

TEST(SceneGoals, EachBoundIsCheckedOnItsSide) {
  for (const SceneGoal& goal : scene_goals()) {
    SCOPED_TRACE(goal.error);
    nlohmann::json errors = all_met();
    // Just past the bound, on the wrong side.
    errors[goal.error] = goal.at_most ? std::nextafter(goal.bound, 1e9) : std::nextafter(goal.bound, -1e9);
    const GoalCheck check = check_scene_goals(errors, {});
    ASSERT_EQ(check.missed.size(), 1u);
    EXPECT_EQ(check.missed.front(), goal.error);
    errors[goal.error] = goal.bound;  // on the bound: met
    EXPECT_TRUE(check_scene_goals(errors, {}).missed.empty());
  }
}

TEST(SceneGoals, MissingOrNanValuesMiss) {
  nlohmann::json errors = all_met();
  errors.erase("psnr_shadow_db");
  errors["table_irradiance_rel"] = std::nan("");
  const GoalCheck check = check_scene_goals(errors, {});
  EXPECT_EQ(check.missed, (std::vector<std::string>{"table_irradiance_rel", "psnr_shadow_db"}));
}

TEST(SceneGoals, NoLampCornerIsNothingToMiss) {
  nlohmann::json errors = all_met();
  errors["lamp_corners"] = 0;
  errors["lamp_corner_rel"] = std::nan("");
  EXPECT_TRUE(check_scene_goals(errors, {}).missed.empty());
}

TEST(SceneGoals, AWarningThatNamesTheLimitExplainsTheMiss) {
  for (const SceneGoal& goal : scene_goals()) {
    if (goal.explained_by.empty()) continue;
    SCOPED_TRACE(goal.error);
    const GoalExplanation& why = goal.explained_by.front();
    nlohmann::json errors = all_met();
    const double missing = goal.at_most ? 2 * goal.bound + 1 : goal.bound - 10;
    errors[goal.error] = missing;
    errors[why.remaining] = goal.bound;  // the rest of the scene meets the goal
    const GoalCheck explained = check_scene_goals(errors, {{why.warning, "why"}});
    EXPECT_TRUE(explained.missed.empty());
    ASSERT_EQ(explained.explained.size(), 1u);
    EXPECT_EQ(explained.explained.front(), goal.error + ": " + why.warning);
    // Another warning explains nothing.
    EXPECT_EQ(check_scene_goals(errors, {{"unrelated", "why"}}).missed.size(), 1u);
    // Nor does the warning when the rest of the scene misses the goal too.
    errors[why.remaining] = missing;
    EXPECT_EQ(check_scene_goals(errors, {{why.warning, "why"}}).missed.size(), 1u);
    errors.erase(why.remaining);
    EXPECT_EQ(check_scene_goals(errors, {{why.warning, "why"}}).missed.size(), 1u);
  }
}

}  // namespace
}  // namespace omnilux::bench
