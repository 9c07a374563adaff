// omnilux cameras, on what this machine has: no V4L2 device need exist, and Aravis is
// asked for its in-process simulated camera by id (no discovery broadcast).
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "tests/daemon/cli_run.h"
#include "omnilux/build_config.h"

namespace omnilux {
namespace {

using testing_cli::CliRun;
using testing_cli::run;

TEST(CamerasCommand, ListsTheAravisSimulatedCameraWithItsRanges) {
  if (!OMNILUX_WITH_ARAVIS) GTEST_SKIP() << "built without Aravis";
  const CliRun r = run({"cameras", "--driver", "aravis", "--aravis-device", "Fake_1"});
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("aravis: 1 device(s) asked for"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("Fake_1  Aravis Fake (serial 1, Fake)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("exposure 10-1e+07 us, gain 0-10x, software trigger"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("Mono8"), std::string::npos) << r.out;
}

TEST(CamerasCommand, V4l2ListsWhatIsThere) {
  const CliRun r = run({"cameras", "--driver", "v4l2"});
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out.rfind("v4l2: ", 0), 0u) << r.out;
}

TEST(CamerasCommand, UnknownDriverIsBadUsage) {
  const CliRun r = run({"cameras", "--driver", "firewire"});
  EXPECT_EQ(r.status, 2);
}

}  // namespace
}  // namespace omnilux
