// The hard-case matrix's quick form (omnilux bench scenes --quick), one test per scene
// file of config/scenes/: the scene through the daemon's whole pipeline against its
// truth, every goal of bench/scene_goals.h met or explained by the map's named warning.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "bench/scene_goals.h"
#include "bench/scenes_bench.h"
#include "bench/stages.h"

namespace omnilux::bench {
namespace {

namespace fs = std::filesystem;

std::vector<fs::path> scenes() {
  Options options;
  options.scenes_dir = (fs::path(OMNILUX_SOURCE_DIR) / "config" / "scenes").string();
  return scene_files(options);
}

class SceneMatrix : public testing::TestWithParam<fs::path> {};

TEST_P(SceneMatrix, MeetsEveryGoalOrNamesWhyNot) {
  Options options;
  options.quick = true;
  options.scene_file = GetParam().string();
  const Report report = run_scenes_bench(options);
  ASSERT_EQ(report.rows().size(), 2u) << report.table();
  for (const Row& row : report.rows()) {
    SCOPED_TRACE(row.params.value("stage", std::string()));
    ASSERT_FALSE(row.params.contains("failure")) << row.params["failure"];
    EXPECT_EQ(row.params["goals_missed"], nlohmann::json::array()) << report.summary() << row.params.dump();
    // Every error a goal holds the scene to was measured.
    for (const SceneGoal& goal : scene_goals()) {
      const bool map_error = goal.error == "room_size_rel" || goal.error == "lamp_corner_rel" ||
                             goal.error == "table_irradiance_rel";
      if (map_error != (row.params["stage"] == "map")) continue;
      if (goal.error == "lamp_corner_rel" && row.error.value("lamp_corners", 0) == 0) continue;
      EXPECT_TRUE(row.error.contains(goal.error)) << goal.error;
    }
  }
}

std::string scene_name(const testing::TestParamInfo<fs::path>& info) {
  std::string name = info.param.stem().string();
  std::replace_if(name.begin(), name.end(), [](char c) { return !std::isalnum(static_cast<unsigned char>(c)); }, '_');
  return name;
}

INSTANTIATE_TEST_SUITE_P(Scenes, SceneMatrix, testing::ValuesIn(scenes()), scene_name);

}  // namespace
}  // namespace omnilux::bench
