// [cameras.replay] start_s: where a replay starts on a recording's light timeline.
#include <gtest/gtest.h>

#include <string>

#include "config/loader.h"

namespace omnilux {
namespace {

// A replayed rig whose viewport camera (cameras[1]) has the replay table given.
std::string rig_with_replay(const std::string& replay_table) {
  return "[daemon]\nstate_dir = \"/tmp/omnilux\"\n\n"
         "[[cameras]]\nname = \"fisheye\"\nrole = \"fisheye\"\ndriver = \"replay\"\ndevice = \"rec\"\n"
         "[[cameras.positions]]\ntag = \"C1\"\nposition_m = [-0.25, 0.3, 0.05]\n"
         "[[cameras.positions]]\ntag = \"C2\"\nposition_m = [0.25, 0.3, 0.05]\n\n"
         "[[cameras]]\nname = \"viewport\"\nrole = \"viewport\"\ndriver = \"replay\"\ndevice = \"rec\"\n"
         "[cameras.replay]\n" +
         replay_table;
}
// The line of the replay table's first key.
constexpr int kReplayKeyLine = 22;

TEST(ReplayOptions, StartSIsWhereTheTimelineStarts) {
  const ConfigLoad load = parse_config(rig_with_replay("start_s = 25.0\n"), "rig.toml");
  ASSERT_TRUE(load.ok()) << load.report();
  EXPECT_EQ(load.config->cameras[1].replay.start_s, 25.0);
  EXPECT_EQ(parse_config(rig_with_replay(""), "rig.toml").config->cameras[1].replay.start_s, 0.0);
}

TEST(ReplayOptions, ANegativeStartSIsOneLineNamingTheKey) {
  const ConfigLoad load = parse_config(rig_with_replay("start_s = -1.0\n"), "rig.toml");
  ASSERT_FALSE(load.ok());
  ASSERT_EQ(load.diagnostics.size(), 1u) << load.report();
  EXPECT_EQ(load.diagnostics[0].path, "cameras[1].replay.start_s");
  EXPECT_EQ(load.diagnostics[0].where.line, kReplayKeyLine);
  EXPECT_EQ(load.diagnostics[0].message, "must be in [0, 1e+07] s, is -1");
}

TEST(ReplayOptions, AStartSPastTheLongestTimelineIsRefused) {
  const ConfigLoad load = parse_config(rig_with_replay("start_s = 1e300\n"), "rig.toml");
  ASSERT_FALSE(load.ok());
  ASSERT_EQ(load.diagnostics.size(), 1u) << load.report();
  EXPECT_EQ(load.diagnostics[0].path, "cameras[1].replay.start_s");
}

}  // namespace
}  // namespace omnilux
