#include "cli/cli.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cli/command.h"
#include "tests/daemon/cli_run.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

using testing_cli::CliRun;
using testing_cli::run;

const std::string kExample = std::string(OMNILUX_SOURCE_DIR) + "/config/examples/lab-replay.toml";

// The example's replay reads a recording that the README's first command makes: its
// keys are what this checks.
TEST(Cli, CheckConfigPrintsTheEffectiveConfiguration) {
  const CliRun r = run({"check-config", "--keys-only", kExample});
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("[daemon]"), std::string::npos);
  EXPECT_NE(r.out.find("[[cameras.positions]]"), std::string::npos);
}

TEST(Cli, CheckConfigOfABrokenCopyExitsTwoNamingFileLineAndKey) {
  const fs::path broken = fs::temp_directory_path() / "omnilux-cli-broken.toml";
  {
    std::ifstream in(kExample);
    std::ofstream out(broken);
    std::string line;
    while (std::getline(in, line)) {
      out << line << '\n';
      if (line == "role = \"fisheye\"") out << "exposures_us = [4000.0, 1000.0]\n";
    }
  }
  const CliRun r = run({"check-config", broken.string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(broken.string() + ":"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(": cameras[1].exposures_us: must be strictly increasing"), std::string::npos) << r.err;
  fs::remove(broken);
}

TEST(Cli, CheckConfigChecksTheFilesARebuildReadsUnlessKeysOnly) {
  const fs::path dir = fs::temp_directory_path() / "omnilux-cli-files";
  fs::create_directories(dir);
  const fs::path config = dir / "rig.toml";
  {
    std::ifstream in(std::string(OMNILUX_SOURCE_DIR) + "/config/examples/lab-sim.toml");
    std::ofstream out(config);
    out << in.rdbuf() << "\n[[objects]]\nname = \"cup\"\nprimitive = \"mesh\"\nmesh_file = \"cup.obj\"\n"
        << "position_m = [0.1, 0.0, 0.0]\nscale_m = 0.05\n";
  }
  const CliRun full = run({"check-config", "-q", config.string()});
  EXPECT_EQ(full.status, 2);
  EXPECT_NE(full.err.find((dir / "cup.obj").string()), std::string::npos) << full.err;
  EXPECT_EQ(run({"check-config", "-q", "--keys-only", config.string()}).status, 0);
  fs::remove_all(dir);
}

TEST(Cli, CheckConfigWithoutFileIsBadUsage) {
  EXPECT_EQ(run({"check-config"}).status, 2);
}

TEST(Cli, UnknownSubcommandOrOptionIsBadUsage) {
  EXPECT_EQ(run({"frobnicate"}).status, 2);
  EXPECT_EQ(run({"check-config", "--no-such-flag", kExample}).status, 2);
  EXPECT_EQ(run({}).status, 2);
}

TEST(Cli, EverySubcommandHasHelp) {
  for (const CommandInfo& info : command_table()) {
    const CliRun r = run({info.name, "--help"});
    EXPECT_EQ(r.status, 0) << info.name;
    EXPECT_NE(r.out.find(info.summary), std::string::npos) << info.name << ":\n" << r.out;
  }
}

TEST(Cli, SubcommandsOfDesignSectionSixAllExist) {
  std::vector<std::string> names;
  for (const CommandInfo& info : command_table()) names.push_back(info.name);
  for (const char* expected :
       {"run", "sim", "record", "calibrate", "hdr", "map", "composite", "probe", "bench", "check-config"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
  }
}

TEST(Cli, SubcommandNotBuiltSaysSoAndFails) {
  for (const CommandInfo& info : command_table()) {
    if (info.make) continue;
    const CliRun r = run({info.name});
    EXPECT_EQ(r.status, 1) << info.name;
    EXPECT_NE(r.err.find("not implemented"), std::string::npos) << info.name;
  }
}

TEST(Cli, UnknownBenchStageIsBadUsage) {
  const CliRun r = run({"bench", "no-such-stage"});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("unknown stage 'no-such-stage'"), std::string::npos) << r.err;
}

TEST(Cli, ReferenceIsMarkdown) {
  const CliRun r = run({"check-config", "--reference"});
  EXPECT_EQ(r.status, 0);
  EXPECT_EQ(r.out.rfind("| key | type | default | meaning |", 0), 0u);
  EXPECT_NE(r.out.find("| `cameras[].exposures_us` |"), std::string::npos);
}

}  // namespace
}  // namespace omnilux
