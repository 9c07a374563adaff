// omnilux record through the CLI: a replayed recording recorded again reads back frame for
// frame; Aravis's in-process fake camera records through the same path; bad input is
// exit 2 with one line; a camera failing mid-bracket leaves no finished recording.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <opencv2/core.hpp>

#include "daemon/progress_bar.h"
#include "drivers/recording.h"
#include "omnilux/build_config.h"
#include "tests/daemon/cli_run.h"
#include "tests/drivers/recording_fixture.h"

namespace omnilux {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using omnilux::testing::RecordingSpec;
using omnilux::testing::TempDir;

using testing_cli::CliRun;
using testing_cli::run;

void write_file(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream(path) << text;
}

const char* kPositions = R"(
[[cameras.positions]]
tag = "C1"
position_m = [-0.25, 0.3, 0.05]

[[cameras.positions]]
tag = "C2"
position_m = [0.25, 0.3, 0.05]
rotation_deg = [0.0, 0.0, 10.0]
)";

// A rig replaying `recording` (relative to the config file, as a user writes it).
std::string replay_rig(const std::string& recording, const std::string& fisheye_faults = "",
                       const std::string& exposures = "250.0, 1000.0, 4000.0") {
  return fmt::format(R"(
[[cameras]]
name = "viewport"
role = "viewport"
driver = "replay"
device = "{0}"
[cameras.replay]
loop = true
paced = false

[[cameras]]
name = "fisheye"
role = "fisheye"
driver = "replay"
device = "{0}"
exposures_us = [{3}]
{1}
{2}
)",
                     recording, fisheye_faults, kPositions, exposures);
}

bool same_pixels(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::countNonZero(a.reshape(1) != b.reshape(1)) == 0;
}

TEST(RecordCommand, RecordingAReplayReadsBackFrameForFrame) {
  TempDir tmp("record-replay");
  const auto source_dir = tmp.path() / "source";
  omnilux::testing::write_recording(source_dir, RecordingSpec{});
  write_file(tmp.path() / "rig.toml", replay_rig("source"));
  const auto out_dir = tmp.path() / "out";

  const CliRun r = run({"record", "--config", (tmp.path() / "rig.toml").string(), "--out", out_dir.string(),
                                "--viewport-frames", "3"});
  ASSERT_EQ(r.status, 0) << r.err;
  // Not a terminal: no progress bar.
  EXPECT_THAT(r.out, Not(HasSubstr("\r")));
  EXPECT_THAT(r.out, HasSubstr("recorded 10 frames of 2 cameras"));

  Result<Recording> source = Recording::open(source_dir);
  Result<Recording> copy = Recording::open(out_dir);
  ASSERT_TRUE(source.ok()) << source.error().message;
  ASSERT_TRUE(copy.ok()) << copy.error().message;
  const RecordingManifest& m = copy->manifest();
  ASSERT_EQ(m.cameras.size(), 2u);
  EXPECT_EQ(m.cameras[1].positions, omnilux::testing::rig_positions());
  EXPECT_EQ(m.cameras[0].pixel_format, PixelFormat::kRgb8);
  EXPECT_EQ(m.cameras[1].pixel_format, PixelFormat::kMono16);

  const std::vector<std::size_t> src_view = source->manifest().frames_of("viewport", FrameRole::kViewport);
  const std::vector<std::size_t> view = m.frames_of("viewport", FrameRole::kViewport);
  ASSERT_EQ(view.size(), 3u);
  for (std::size_t i = 0; i < view.size(); ++i) {
    EXPECT_TRUE(same_pixels(*copy->load_image(m.frames[view[i]]),
                            *source->load_image(source->manifest().frames[src_view[i]])))
        << "viewport frame " << i;
  }
  // The replay loops, so the calibration frame is the first viewport frame again.
  const std::vector<std::size_t> calibration = m.frames_of("viewport", FrameRole::kCalibration);
  ASSERT_EQ(calibration.size(), 1u);
  EXPECT_TRUE(same_pixels(*copy->load_image(m.frames[calibration[0]]),
                          *source->load_image(source->manifest().frames[src_view[0]])));

  for (const char* tag : {"C1", "C2"}) {
    const std::vector<std::size_t> src = source->manifest().frames_of("fisheye", FrameRole::kBracket, tag);
    const std::vector<std::size_t> got = m.frames_of("fisheye", FrameRole::kBracket, tag);
    ASSERT_EQ(got.size(), src.size()) << tag;
    for (std::size_t i = 0; i < got.size(); ++i) {
      const RecordedFrame& g = m.frames[got[i]];
      const RecordedFrame& s = source->manifest().frames[src[i]];
      EXPECT_EQ(g.exposure_us, s.exposure_us) << tag << " " << i;
      EXPECT_EQ(g.requested_exposure_us, s.exposure_us) << tag << " " << i;
      EXPECT_TRUE(same_pixels(*copy->load_image(g), *source->load_image(s))) << tag << " " << i;
    }
  }
}

TEST(RecordCommand, BadConfigIsOneLineAndExit2) {
  TempDir tmp("record-bad-config");
  write_file(tmp.path() / "rig.toml", "[[cameras]]\nname = \"v\"\nrole = \"viewport\"\ndriver = \"replay\"\n"
                                      "devise = \"x\"\nwidth = -3\n");
  const CliRun r =
      run({"record", "--config", (tmp.path() / "rig.toml").string(), "--out", (tmp.path() / "out").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("rig.toml:"));
  EXPECT_FALSE(std::filesystem::exists(tmp.path() / "out"));
}

TEST(RecordCommand, MissingConfigIsExit2) {
  TempDir tmp("record-no-config");
  const CliRun r = run(
      {"record", "--config", (tmp.path() / "nope.toml").string(), "--out", (tmp.path() / "out").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(RecordCommand, RefusesAFolderThatHoldsSomething) {
  TempDir tmp("record-not-empty");
  omnilux::testing::write_recording(tmp.path() / "source");
  write_file(tmp.path() / "rig.toml", replay_rig("source"));
  write_file(tmp.path() / "out" / "keep.txt", "mine");
  const CliRun r = run({"record", "--config", (tmp.path() / "rig.toml").string(), "--out",
                                (tmp.path() / "out").string(), "--viewport-frames", "1"});
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_THAT(r.err, HasSubstr("out"));
}

TEST(RecordCommand, ARecordingThatEndsIsARuntimeFailure) {
  TempDir tmp("record-ended");
  omnilux::testing::write_recording(tmp.path() / "source");
  std::string rig = replay_rig("source");
  rig.replace(rig.find("loop = true"), 11, "loop = false");
  write_file(tmp.path() / "rig.toml", rig);
  // 3 recorded viewport frames, 5 asked for (and a calibration frame).
  const CliRun r = run({"record", "--config", (tmp.path() / "rig.toml").string(), "--out",
                                (tmp.path() / "out").string(), "--viewport-frames", "5"});
  EXPECT_EQ(r.status, 1);
  EXPECT_THAT(r.err, HasSubstr("the recording ended after 3 frames"));
  EXPECT_FALSE(std::filesystem::exists(tmp.path() / "out" / kManifestFile));
}

TEST(RecordCommand, DisconnectMidBracketLeavesNoFinishedRecording) {
  TempDir tmp("record-disconnect");
  omnilux::testing::write_recording(tmp.path() / "source");
  // Frame 1 of the fisheye's stream: the bracket at C1 has one frame when it vanishes.
  write_file(tmp.path() / "rig.toml", replay_rig("source", "[cameras.faults]\ndisconnect_frame = 1\n"));
  const CliRun r = run({"record", "--config", (tmp.path() / "rig.toml").string(), "--out",
                                (tmp.path() / "out").string(), "--viewport-frames", "1"});
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("camera 'fisheye'"));
  EXPECT_THAT(r.err, HasSubstr("disconnected at frame 1"));
  EXPECT_FALSE(std::filesystem::exists(tmp.path() / "out" / kManifestFile));
  // Nothing of the failed bracket was written.
  EXPECT_FALSE(std::filesystem::exists(tmp.path() / "out" / "frames" / "fisheye"));
}

// The fake keeps ExposureTime in a float register: read back it is the asked value
// rounded to float (about 6e-8 relative).
constexpr double kRegisterRoundingRel = 1e-6;

TEST(RecordCommand, RecordsAravisFakeCameras) {
  if (!OMNILUX_WITH_ARAVIS) GTEST_SKIP() << "built without Aravis";
  TempDir tmp("record-aravis");
  write_file(tmp.path() / "rig.toml", fmt::format(R"(
[[cameras]]
name = "viewport"
role = "viewport"
driver = "aravis"
device = "Fake_1"
pixel_format = "mono8"
width = 64
height = 48
exposure_us = 2000.0

[[cameras]]
name = "fisheye"
role = "fisheye"
driver = "aravis"
device = "Fake_1"
pixel_format = "mono8"
width = 64
height = 48
exposures_us = [500.0, 2000.0, 8000.0]
{}
)",
                                                  kPositions));
  const auto out_dir = tmp.path() / "out";
  const CliRun r = run({"record", "--config", (tmp.path() / "rig.toml").string(), "--out", out_dir.string(),
                                "--viewport-frames", "2"});
  ASSERT_EQ(r.status, 0) << r.err;
  Result<Recording> rec = Recording::open(out_dir);
  ASSERT_TRUE(rec.ok()) << rec.error().message;
  const RecordingManifest& m = rec->manifest();
  EXPECT_EQ(m.frames_of("viewport", FrameRole::kViewport).size(), 2u);
  EXPECT_EQ(m.frames_of("viewport", FrameRole::kCalibration).size(), 1u);
  for (const char* tag : {"C1", "C2"}) {
    const std::vector<std::size_t> bracket = m.frames_of("fisheye", FrameRole::kBracket, tag);
    ASSERT_EQ(bracket.size(), 3u) << tag;
    const std::vector<double> asked = {500, 2000, 8000};
    for (std::size_t i = 0; i < bracket.size(); ++i) {
      EXPECT_EQ(m.frames[bracket[i]].requested_exposure_us, asked[i]) << tag;
      EXPECT_NEAR(m.frames[bracket[i]].exposure_us, asked[i], kRegisterRoundingRel * asked[i]) << tag;
    }
  }
  // And the recording replays, bracket for bracket.
  write_file(tmp.path() / "replay.toml", replay_rig("out", "", "500.0, 2000.0, 8000.0"));
  const CliRun again = run({"record", "--config", (tmp.path() / "replay.toml").string(), "--out",
                                    (tmp.path() / "again").string(), "--viewport-frames", "2"});
  ASSERT_EQ(again.status, 0) << again.err;
  Result<Recording> copy = Recording::open(tmp.path() / "again");
  ASSERT_TRUE(copy.ok()) << copy.error().message;
  const std::vector<std::size_t> a = m.frames_of("fisheye", FrameRole::kBracket, "C2");
  const std::vector<std::size_t> b = copy->manifest().frames_of("fisheye", FrameRole::kBracket, "C2");
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_TRUE(same_pixels(*rec->load_image(m.frames[a[i]]), *copy->load_image(copy->manifest().frames[b[i]])));
  }
}

TEST(ProgressBar, RendersDoneOfTotal) {
  EXPECT_EQ(ProgressBar::render(0, 10, 10, "start"), "[----------]  0/10  start");
  EXPECT_EQ(ProgressBar::render(5, 10, 10, "half"), "[#####-----]  5/10  half");
  EXPECT_EQ(ProgressBar::render(12, 10, 4, "over"), "[####] 10/10  over");
  EXPECT_EQ(ProgressBar::render(0, 0, 4, "empty"), "[####] 0/0  empty");
}

TEST(ProgressBar, DisabledDrawsNothing) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    ProgressBar bar(f, false, 3);
    bar.advance("a");
    bar.advance("b");
    EXPECT_EQ(bar.done(), 2);
  }
  EXPECT_EQ(std::ftell(f), 0);
  {
    ProgressBar bar(f, true, 2, 4);
    bar.advance("long label");
    bar.advance("x");
  }
  std::rewind(f);
  char buffer[256] = {};
  const std::size_t n = std::fread(buffer, 1, sizeof buffer - 1, f);
  std::fclose(f);
  const std::string drawn(buffer, n);
  // The shorter second label blanks out what the first left behind; one newline at the end.
  EXPECT_EQ(drawn, "\r[##--] 1/2  long label\r[####] 2/2  x         \n");
}

}  // namespace
}  // namespace omnilux
