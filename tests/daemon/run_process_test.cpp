// `omnilux run` as a process: the control API answers, SIGHUP with a broken config keeps
// the running one, SIGHUP with a good one applies it, SIGTERM exits 0 within 2 s. The
// rig is a small replay recording (tests/daemon/runtime_fakes.h) with the real map
// pipeline of the binary.
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <thread>

#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "tests/daemon/child_process.h"
#include "tests/daemon/runtime_fakes.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using testing::eventually;
using testing::free_port;
using testing::Process;
using testing::read_all;

// SIGTERM must end the service within 2 s (docs/DESIGN.md §5, the unit's TimeoutStopSec is larger).
constexpr auto kStopBudget = 2000ms;

std::string rig_toml(const fs::path& recording, const fs::path& work, int port, int every_n) {
  return "[daemon]\nstate_dir = \"" + (work / "state").string() + "\"\nhttp_listen = \"127.0.0.1:" +
         std::to_string(port) +
         "\"\nlog_level = \"info\"\n\n"
         "[[cameras]]\nname = \"viewport\"\nrole = \"viewport\"\ndriver = \"replay\"\ndevice = \"" +
         recording.string() + "\"\nwidth = 64\nheight = 48\n[cameras.replay]\nloop = true\n\n" +
         "[[cameras]]\nname = \"fisheye\"\nrole = \"fisheye\"\ndriver = \"replay\"\ndevice = \"" +
         recording.string() +
         "\"\nwidth = 32\nheight = 32\nexposures_us = [1000.0, 4000.0]\n"
         "[[cameras.positions]]\ntag = \"C1\"\nposition_m = [-0.25, 0.3, 0.05]\n"
         "[[cameras.positions]]\ntag = \"C2\"\nposition_m = [0.25, 0.3, 0.05]\n\n"
         "[[outputs]]\nkind = \"files\"\ndir = \"out\"\nevery_n = " +
         std::to_string(every_n) + "\n\n[[outputs]]\nkind = \"http\"\n";
}

class RunProcessTest : public ::testing::Test {
 protected:
  void SetUp() override {
    work_ = fs::temp_directory_path() / ("omnilux-run-test-" + std::to_string(::getpid()));
    fs::remove_all(work_);
    fs::create_directories(work_);
    testing::write_test_recording(work_ / "recording");
    port_ = free_port();
    config_ = work_ / "rig.toml";
    std::ofstream(config_) << rig_toml(work_ / "recording", work_, port_, 5);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(work_);
  }

  std::optional<nlohmann::json> status() const {
    httplib::Client client("127.0.0.1", port_);
    client.set_connection_timeout(1s);
    auto r = client.Get("/status");
    if (!r || r->status != 200) return std::nullopt;
    return nlohmann::json::parse(r->body);
  }

  fs::path work_;
  fs::path config_;
  int port_ = 0;
};

TEST_F(RunProcessTest, AnswersReloadsAndStopsOnSignals) {
  Process daemon({OMNILUX_BINARY, "run", "--config", config_.string()}, work_ / "run.log");
  ASSERT_TRUE(daemon.ok());
  ASSERT_TRUE(eventually([&] {
    auto s = status();
    return s && (*s)["compositor"]["composites"].get<int>() > 0;
  })) << read_all(work_ / "run.log");

  httplib::Client client("127.0.0.1", port_);
  auto metrics = client.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metrics->status, 200);
  EXPECT_NE(metrics->body.find("omnilux_up 1"), std::string::npos);

  // A broken config: the daemon logs it, keeps running with the old one.
  std::ofstream(config_) << "[daemon]\nhttp_listen = 42\n[[cameras]]\nnme = \"x\"\n";
  daemon.signal(SIGHUP);
  ASSERT_TRUE(eventually([&] {
    auto s = status();
    return s && (*s)["config"]["reloads_failed"] == 1;
  })) << read_all(work_ / "run.log");
  EXPECT_TRUE(daemon.running());
  auto s = status();
  ASSERT_TRUE(s);
  EXPECT_NE((*s)["config"]["last_reload_error"].get<std::string>().find("rig.toml"), std::string::npos);
  EXPECT_EQ((*s)["cameras"].size(), 2U);

  // A good config again: applied.
  std::ofstream(config_) << rig_toml(work_ / "recording", work_, port_, 1);
  daemon.signal(SIGHUP);
  ASSERT_TRUE(eventually([&] {
    auto st = status();
    return st && (*st)["config"]["reloads_ok"] == 1;
  })) << read_all(work_ / "run.log");

  const auto t0 = std::chrono::steady_clock::now();
  daemon.signal(SIGTERM);
  const std::optional<int> exit = daemon.wait_exit(kStopBudget);
  ASSERT_TRUE(exit) << "still running " << kStopBudget.count() << " ms after SIGTERM\n" << read_all(work_ / "run.log");
  EXPECT_EQ(*exit, 0) << read_all(work_ / "run.log");
  EXPECT_LT(std::chrono::steady_clock::now() - t0, kStopBudget);
  EXPECT_FALSE(fs::is_empty(work_ / "out"));  // relative to the config file's folder
}

TEST_F(RunProcessTest, ABadConfigExitsWithStatus2) {
  std::ofstream(config_) << "[daemon]\nhttp_listen = 42\n";
  Process daemon({OMNILUX_BINARY, "run", "--config", config_.string()}, work_ / "run.log");
  ASSERT_TRUE(daemon.ok());
  const std::optional<int> exit = daemon.wait_exit(10s);
  ASSERT_TRUE(exit);
  EXPECT_EQ(*exit, 2);
  EXPECT_NE(read_all(work_ / "run.log").find("daemon.http_listen"), std::string::npos);
}

// A second daemon configured on the running one's state folder: one line naming the
// folder and the holder's pid, exit 2; the first runs on.
TEST_F(RunProcessTest, ASecondInstanceOnTheSameStateFolderExitsWithStatus2) {
  Process first({OMNILUX_BINARY, "run", "--config", config_.string()}, work_ / "run.log");
  ASSERT_TRUE(first.ok());
  ASSERT_TRUE(eventually([&] { return status().has_value(); })) << read_all(work_ / "run.log");
  const fs::path other = work_ / "other.toml";
  std::ofstream(other) << rig_toml(work_ / "recording", work_, free_port(), 5);
  Process second({OMNILUX_BINARY, "run", "--config", other.string()}, work_ / "second.log");
  ASSERT_TRUE(second.ok());
  const std::optional<int> exit = second.wait_exit(10s);
  const std::string log = read_all(work_ / "second.log");
  ASSERT_TRUE(exit) << log;
  EXPECT_EQ(*exit, 2) << log;
  EXPECT_NE(log.find((work_ / "state").string() + " is in use by another omnilux daemon (pid "), std::string::npos)
      << log;
  EXPECT_TRUE(first.running());
  first.signal(SIGTERM);
  EXPECT_TRUE(first.wait_exit(kStopBudget)) << read_all(work_ / "run.log");
}

// `text` with its one `from` replaced by `to`.
std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return at == std::string::npos ? text : text.replace(at, from.size(), to);
}

// A reload to a config the next rebuild could not use is refused naming the file and
// the field, and the daemon runs on with the last good one: each config fault of the
// bad-input suite (tests/bad_input) that a running daemon can be sent. (The bounds
// themselves are the options' validate() and the files outputs' preparation.)
TEST_F(RunProcessTest, AReloadToAnUnusableConfigIsRefusedAndTheDaemonRunsOn) {
  Process daemon({OMNILUX_BINARY, "run", "--config", config_.string()}, work_ / "run.log");
  ASSERT_TRUE(daemon.ok());
  ASSERT_TRUE(eventually([&] { return status().has_value(); })) << read_all(work_ / "run.log");
  const std::string good = rig_toml(work_ / "recording", work_, port_, 5);
  std::ofstream(work_ / "a-file") << "a file, not a folder\n";
  const std::string c2 = "position_m = [0.25, 0.3, 0.05]";
  const std::string exposures = "exposures_us = [1000.0, 4000.0]";
  const std::pair<std::string, std::string> bad[] = {
      {good + "\n[render]\nthreads = 100000\n", "render.threads"},
      {good + "\n[[objects]]\nname = \"ball\"\nprimitive = \"sphere\"\nposition_m = [1e300, 0, 0]\n", "position_m"},
      {good + "\n[[objects]]\nname = \"ball\"\nprimitive = \"sphere\"\nposition_m = [nan, 0, 0]\n", "position_m"},
      {good + "\n[render]\ntable_extent_m = [-1e300, -0.3, 0.8, 0.6]\n", "render.table_extent_m[0]"},
      {good + "\n[map]\nrebuild_interval_s = 1e300\n", "map.rebuild_interval_s"},
      {replaced(good, c2, "position_m = [-0.25, 0.3, 0.05]"), "cameras[1].positions[1].position_m"},
      {replaced(good, c2, "position_m = [1e300, 0.3, 0.05]"), "cameras[1].positions[1].position_m[0]"},
      {replaced(good, "width = 64\nheight = 48", "width = 100000\nheight = 100000"), "cameras[0].width"},
      {replaced(good, "height = 48", "height = 48\nframe_rate_hz = 1e300"), "cameras[0].frame_rate_hz"},
      {replaced(good, "[cameras.replay]", "[cameras.faults]\ndelay_frame = 3\ndelay_ms = 1e300\n[cameras.replay]"),
       "cameras[0].faults.delay_ms"},
      {replaced(good, exposures, "exposures_us = [1000.0, inf]"), "cameras[1].exposures_us"},
      {replaced(good, exposures, "exposures_us = [1000.0, 1e300]"), "cameras[1].exposures_us[1]"},
      {replaced(good, "dir = \"out\"", "dir = \"" + (work_ / "a-file").string() + "\""), "outputs[0].dir"},
  };
  int refused = 0;
  for (const auto& [text, field] : bad) {
    SCOPED_TRACE(field);
    std::ofstream(config_) << text;
    daemon.signal(SIGHUP);
    ++refused;
    ASSERT_TRUE(eventually([&] {
      auto s = status();
      return s && (*s)["config"]["reloads_failed"] == refused;
    })) << read_all(work_ / "run.log");
    const auto s = status();
    ASSERT_TRUE(s);
    const std::string why = (*s)["config"]["last_reload_error"].get<std::string>();
    EXPECT_NE(why.find("rig.toml"), std::string::npos) << why;
    EXPECT_NE(why.find(field), std::string::npos) << why;
    EXPECT_EQ((*s)["config"]["reloads_ok"], 0);
    EXPECT_TRUE(daemon.running());
  }
  daemon.signal(SIGTERM);
  const std::optional<int> exit = daemon.wait_exit(kStopBudget);
  ASSERT_TRUE(exit) << read_all(work_ / "run.log");
  EXPECT_EQ(*exit, 0);
}

}  // namespace
}  // namespace omnilux
